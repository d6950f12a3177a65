#include "core/ply_io.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/error.h"

namespace geoalign {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

fs::path TestDir(const std::string& name) {
  const fs::path d = fs::path(GEOALIGN_TEST_TMP_DIR) / ("ply_" + name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

void WriteText(const fs::path& p, const std::string& s) {
  std::ofstream out(p, std::ios::binary);
  out << s;
}

GaussianSplats RandomSplats(int n, int degree, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> g(0.0f, 1.0f);
  GaussianSplats s;
  s.sh_degree = degree;
  const int k = s.NumShCoefficients();
  for (int i = 0; i < n; ++i) {
    for (int c = 0; c < 3; ++c) s.positions.push_back(10 * g(rng));
    for (int j = 0; j < 3 * k; ++j) s.sh.push_back(g(rng));
    s.opacity_logit.push_back(g(rng));
    for (int c = 0; c < 3; ++c) s.log_scales.push_back(g(rng) - 2);
    for (int c = 0; c < 4; ++c) s.rotations.push_back(g(rng));
  }
  return s;
}

void ExpectSameSplats(const GaussianSplats& a, const GaussianSplats& b) {
  EXPECT_EQ(a.sh_degree, b.sh_degree);
  EXPECT_EQ(a.origin, b.origin);
  EXPECT_EQ(a.positions, b.positions);
  EXPECT_EQ(a.sh, b.sh);
  EXPECT_EQ(a.opacity_logit, b.opacity_logit);
  EXPECT_EQ(a.log_scales, b.log_scales);
  EXPECT_EQ(a.rotations, b.rotations);
}

// The message of the BadInput error thrown by fn; fails when none.
template <typename F>
std::string BadInputMessage(F&& fn) {
  try {
    fn();
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kBadInput);
    return e.what();
  }
  ADD_FAILURE() << "no error thrown";
  return "";
}

TEST(PlyIo, SplatsRoundTripBinaryAndAsciiEveryDegree) {
  const fs::path d = TestDir("roundtrip");
  for (int degree = 0; degree <= 3; ++degree) {
    for (bool binary : {true, false}) {
      GaussianSplats s = RandomSplats(57, degree, 7 + degree);
      s.origin = Eigen::Vector3d(500123.25, 4649876.5, 212.125);
      const std::string path =
          (d / ("s" + std::to_string(degree) + (binary ? "b" : "a") + ".ply")).string();
      PlyWriteOptions opt;
      opt.binary = binary;
      WriteSplatsPly(path, s, {"made by the test", "crs EPSG:32633"}, opt);
      std::vector<std::string> comments;
      const GaussianSplats r = ReadSplatsPly(path, &comments);
      ExpectSameSplats(s, r);
      EXPECT_THAT(comments, ::testing::ElementsAre("made by the test", "crs EPSG:32633"));
    }
  }
  // No temporary files left behind.
  for (const auto& e : fs::directory_iterator(d)) {
    EXPECT_EQ(e.path().string().find(".tmp-"), std::string::npos) << e.path();
  }
}

TEST(PlyIo, FRestIsChannelMajorAsTheReferenceWritesIt) {
  // Degree 1: f_rest_0..2 are red coefficients 1..3, 3..5 green, 6..8 blue.
  const fs::path p = TestDir("order") / "one.ply";
  std::string text =
      "ply\nformat ascii 1.0\nelement vertex 1\n"
      "property float x\nproperty float y\nproperty float z\n"
      "property float nx\nproperty float ny\nproperty float nz\n"
      "property float f_dc_0\nproperty float f_dc_1\nproperty float f_dc_2\n";
  for (int r = 0; r < 9; ++r) text += "property float f_rest_" + std::to_string(r) + "\n";
  text +=
      "property float opacity\nproperty float scale_0\nproperty float scale_1\n"
      "property float scale_2\nproperty float rot_0\nproperty float rot_1\n"
      "property float rot_2\nproperty float rot_3\nend_header\n"
      "1 2 3 0 0 0 100 200 300 11 12 13 21 22 23 31 32 33 0.5 -1 -2 -3 1 0 0 0\n";
  WriteText(p, text);
  const GaussianSplats s = ReadSplatsPly(p.string());
  ASSERT_EQ(s.size(), 1u);
  EXPECT_EQ(s.sh_degree, 1);
  // sh[k * 3 + c]
  EXPECT_EQ(s.sh[0 * 3 + 0], 100);
  EXPECT_EQ(s.sh[0 * 3 + 2], 300);
  EXPECT_EQ(s.sh[1 * 3 + 0], 11);  // red coefficient 1
  EXPECT_EQ(s.sh[3 * 3 + 0], 13);  // red coefficient 3
  EXPECT_EQ(s.sh[1 * 3 + 1], 21);  // green coefficient 1
  EXPECT_EQ(s.sh[2 * 3 + 2], 32);  // blue coefficient 2
  EXPECT_EQ(s.opacity_logit[0], 0.5f);
  EXPECT_EQ(s.log_scales[2], -3.0f);
  EXPECT_EQ(s.rotations[0], 1.0f);
}

std::string SplatHeader(const std::string& format, int count, bool with_opacity = true,
                        int num_rest = 0) {
  std::string h = "ply\nformat " + format + " 1.0\nelement vertex " + std::to_string(count) +
                  "\nproperty float x\nproperty float y\nproperty float z\n"
                  "property float f_dc_0\nproperty float f_dc_1\nproperty float f_dc_2\n";
  for (int r = 0; r < num_rest; ++r) h += "property float f_rest_" + std::to_string(r) + "\n";
  if (with_opacity) h += "property float opacity\n";
  h += "property float scale_0\nproperty float scale_1\nproperty float scale_2\n"
       "property float rot_0\nproperty float rot_1\nproperty float rot_2\nproperty float rot_3\n"
       "end_header\n";
  return h;
}

TEST(PlyIo, RejectsBrokenSplatFilesNamingTheFileAndTheProblem) {
  const fs::path d = TestDir("broken");
  const std::string row = "0 0 0 1 1 1 0.5 -1 -1 -1 1 0 0 0\n";
  struct Case {
    std::string name, content, expect;
  } cases[] = {
      {"missing_opacity", SplatHeader("ascii", 1, false) + "0 0 0 1 1 1 -1 -1 -1 1 0 0 0\n",
       "missing property 'opacity'"},
      {"nan", SplatHeader("ascii", 1) + "0 nan 0 1 1 1 0.5 -1 -1 -1 1 0 0 0\n", "'y' is NaN"},
      {"inf", SplatHeader("ascii", 1) + "0 0 0 1 1 1 inf -1 -1 -1 1 0 0 0\n",
       "'opacity' is infinite"},
      {"rest_count",
       SplatHeader("ascii", 1, true, 5) + "0 0 0 1 1 1 1 2 3 4 5 0.5 -1 -1 -1 1 0 0 0\n",
       "wrong number of f_rest_* properties: 5"},
      {"short_ascii", SplatHeader("ascii", 3) + row + row, "truncated data"},
      {"extra_ascii", SplatHeader("ascii", 1) + row + row, "counts in the header are wrong"},
      {"unknown_format", SplatHeader("binary_middle_endian", 1) + row, "unknown PLY format"},
      {"not_ply", "hello\n", "not a PLY file"},
      {"no_end_header", "ply\nformat ascii 1.0\nelement vertex 1\n", "no 'end_header'"},
      {"not_number", SplatHeader("ascii", 1) + "0 0 zero 1 1 1 0.5 -1 -1 -1 1 0 0 0\n",
       "'z' is not a number"},
      {"zero_rotation", SplatHeader("ascii", 1) + "0 0 0 1 1 1 0.5 -1 -1 -1 0 0 0 0\n",
       "rotation rot_0..3 is zero"},
      {"no_vertex", "ply\nformat ascii 1.0\nelement face 0\nend_header\n", "no element 'vertex'"},
  };
  for (const Case& c : cases) {
    const fs::path p = d / (c.name + ".ply");
    WriteText(p, c.content);
    const std::string msg = BadInputMessage([&] { ReadSplatsPly(p.string()); });
    EXPECT_THAT(msg, HasSubstr(p.string())) << c.name;
    EXPECT_THAT(msg, HasSubstr(c.expect)) << c.name;
  }
  EXPECT_THAT(BadInputMessage([&] { ReadSplatsPly((d / "absent.ply").string()); }),
              HasSubstr("cannot read"));
  // No splats is not corrupt: zero splats, as an empty point or mesh PLY reads.
  WriteText(d / "empty.ply", SplatHeader("ascii", 0));
  EXPECT_EQ(ReadSplatsPly((d / "empty.ply").string()).size(), 0u);
}

TEST(PlyIo, RejectsTruncatedAndOverlongBinary) {
  const fs::path d = TestDir("binary");
  GaussianSplats s = RandomSplats(100, 3, 3);
  const fs::path good = d / "good.ply";
  WriteSplatsPly(good.string(), s);
  std::ifstream in(good, std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  WriteText(d / "cut.ply", bytes.substr(0, bytes.size() - 100));
  EXPECT_THAT(BadInputMessage([&] { ReadSplatsPly((d / "cut.ply").string()); }),
              HasSubstr("declares 100 rows, more than the file's"));
  WriteText(d / "long.ply", bytes + "xxxx");
  EXPECT_THAT(BadInputMessage([&] { ReadSplatsPly((d / "long.ply").string()); }),
              HasSubstr("counts in the header are wrong"));
  // A NaN in binary data, found and named.
  GaussianSplats bad = s;
  bad.log_scales[3 * 42 + 1] = std::nanf("");
  WriteSplatsPly((d / "nan.ply").string(), bad);
  EXPECT_THAT(BadInputMessage([&] { ReadSplatsPly((d / "nan.ply").string()); }),
              HasSubstr("row 42: property 'scale_1' is NaN"));
}

// A binary splat file is parsed on the cores in parts of a block: it reads
// as one thread reads it, and of two bad rows in different parts (or in
// one) the first in the file is named.
TEST(PlyIo, SplatsParsedOnTheCoresReadAndFailAsOneThread) {
  const fs::path d = TestDir("parallel");
  const GaussianSplats s = RandomSplats(30000, 1, 7);  // one 8 MB block, over 8192 rows
  WriteSplatsPly((d / "good.ply").string(), s);
  const GaussianSplats back = ReadSplatsPly((d / "good.ply").string());
  EXPECT_EQ(back.positions, s.positions);
  EXPECT_EQ(back.sh, s.sh);
  EXPECT_EQ(back.rotations, s.rotations);
  for (const auto& [first, second] : {std::pair<int, int>{4000, 25000}, {26000, 29000}}) {
    GaussianSplats bad = s;
    bad.opacity_logit[second] = std::nanf("");
    bad.positions[3 * first] = std::nanf("");
    WriteSplatsPly((d / "nan.ply").string(), bad);
    EXPECT_THAT(BadInputMessage([&] { ReadSplatsPly((d / "nan.ply").string()); }),
                HasSubstr("row " + std::to_string(first) + ": property 'x' is NaN"));
  }
}

TEST(PlyIo, ReadsBigEndianAndDoubleAndExtraProperties) {
  const fs::path p = TestDir("be") / "be.ply";
  std::string h =
      "ply\nformat binary_big_endian 1.0\ncomment offset 1000 2000 3.5\nelement vertex 1\n"
      "property double x\nproperty double y\nproperty double z\nproperty uchar red\n"
      "property uchar green\nproperty uchar blue\nproperty float quality\nend_header\n";
  auto be = [](auto v) {
    std::string b(sizeof(v), '\0');
    std::memcpy(b.data(), &v, sizeof(v));
    std::reverse(b.begin(), b.end());
    return b;
  };
  std::string body = be(1.5) + be(-2.25) + be(3.0) + "\x0a\x14\x1e" + be(7.0f);
  WriteText(p, h + body);
  const PointCloud c = ReadPointsPly(p.string());
  ASSERT_EQ(c.size(), 1u);
  EXPECT_EQ(c.origin, Eigen::Vector3d(1000, 2000, 3.5));
  EXPECT_EQ(c.positions[0], Eigen::Vector3d(1.5, -2.25, 3.0));
  EXPECT_EQ(c.colors[0], (Eigen::Matrix<uint8_t, 3, 1>(10, 20, 30)));
  EXPECT_TRUE(c.normals.empty());
}

TEST(PlyIo, PointsRoundTripWithColoursNormalsAndOffset) {
  const fs::path d = TestDir("points");
  PointCloud c;
  c.origin = Eigen::Vector3d(600000, 5000000, 100);
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> u(-50, 50);
  for (int i = 0; i < 200; ++i) {
    c.positions.emplace_back(u(rng), u(rng), u(rng));
    c.colors.emplace_back(i % 256, (3 * i) % 256, 255 - i % 256);
    c.normals.emplace_back(0.0f, 0.0f, 1.0f);
    c.track_lengths.push_back(i % 7 + 2);
  }
  for (bool binary : {true, false}) {
    PlyWriteOptions opt;
    opt.binary = binary;
    opt.double_positions = true;
    const std::string path = (d / (binary ? "b.ply" : "a.ply")).string();
    WritePointsPly(path, c, {"offset 1 2 3", "hello"}, opt);
    std::vector<std::string> comments;
    const PointCloud r = ReadPointsPly(path, &comments);
    EXPECT_EQ(r.origin, c.origin);
    EXPECT_EQ(r.positions, c.positions);
    EXPECT_EQ(r.colors, c.colors);
    EXPECT_EQ(r.normals, c.normals);
    EXPECT_EQ(r.track_lengths, c.track_lengths);
    EXPECT_THAT(comments, ::testing::ElementsAre("hello"));  // the origin owns the offset line
  }
  // Float colours in 0..1 are scaled; a partial colour is an error.
  WriteText(d / "fc.ply",
            "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
            "property float z\nproperty float red\nproperty float green\nproperty float blue\n"
            "end_header\n0 0 0 1 0.5 0\n");
  EXPECT_EQ(ReadPointsPly((d / "fc.ply").string()).colors[0],
            (Eigen::Matrix<uint8_t, 3, 1>(255, 128, 0)));
  WriteText(d / "rg.ply",
            "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
            "property float z\nproperty uchar red\nproperty uchar green\nend_header\n0 0 0 1 2\n");
  EXPECT_THAT(BadInputMessage([&] { ReadPointsPly((d / "rg.ply").string()); }),
              HasSubstr("red, green, blue"));
}

TEST(PlyIo, MeshesReadPolygonsAsFansAndCheckIndices) {
  const fs::path d = TestDir("mesh");
  const std::string head =
      "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
      "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
      "0 0 0\n1 0 0\n1 1 0\n0 1 1\n";
  WriteText(d / "quad.ply", head + "4 0 1 2 3\n");
  const TriangleMesh m = ReadMeshPly((d / "quad.ply").string());
  ASSERT_EQ(m.faces.size(), 2u);
  EXPECT_EQ(m.faces[0], Eigen::Vector3i(0, 1, 2));
  EXPECT_EQ(m.faces[1], Eigen::Vector3i(0, 2, 3));
  EXPECT_EQ(m.vertices[3], Eigen::Vector3d(0, 1, 1));
  WriteText(d / "bad.ply", head + "3 0 1 4\n");
  EXPECT_THAT(BadInputMessage([&] { ReadMeshPly((d / "bad.ply").string()); }),
              HasSubstr("vertex index 4"));
  WriteText(d / "short.ply", head + "3 0 1\n");
  EXPECT_THAT(BadInputMessage([&] { ReadMeshPly((d / "short.ply").string()); }),
              HasSubstr("truncated"));

  TriangleMesh w = m;
  w.colors.assign(4, Eigen::Matrix<uint8_t, 3, 1>(1, 2, 3));
  for (bool binary : {true, false}) {
    PlyWriteOptions opt;
    opt.binary = binary;
    WriteMeshPly((d / "w.ply").string(), w, {}, opt);
    const TriangleMesh r = ReadMeshPly((d / "w.ply").string());
    EXPECT_EQ(r.vertices, w.vertices);
    EXPECT_EQ(r.faces, w.faces);
    EXPECT_EQ(r.colors, w.colors);
  }
}

// The bulk binary path picks each property at its byte offset: mixed types
// (a leading uchar, a double), little endian, an element after the vertices.
TEST(PlyIo, BinarySplatsWithMixedTypesAreReadByOffset) {
  const fs::path p = TestDir("mixed") / "mixed.ply";
  std::string h =
      "ply\nformat binary_little_endian 1.0\nelement vertex 2\nproperty uchar flag\n"
      "property double x\nproperty float y\nproperty float z\n";
  for (const char* name : {"f_dc_0", "f_dc_1", "f_dc_2", "opacity", "scale_0", "scale_1", "scale_2",
                           "rot_0", "rot_1", "rot_2", "rot_3"}) {
    h += std::string("property float ") + name + "\n";
  }
  h += "element extra 2\nproperty int id\nend_header\n";
  auto le = [](auto v) {
    std::string b(sizeof(v), '\0');
    std::memcpy(b.data(), &v, sizeof(v));
    return b;
  };
  std::string body;
  for (int i = 0; i < 2; ++i) {
    body += le(static_cast<uint8_t>(7)) + le(100.5 + i) + le(-2.0f * i) + le(3.25f);
    for (float f : {0.1f, 0.2f, 0.3f + i, -1.0f, -2.0f, -3.0f, -4.0f - i, 1.0f, 0.0f, 0.0f, 0.5f})
      body += le(f);
  }
  body += le(int32_t{11}) + le(int32_t{12});
  WriteText(p, h + body);
  const GaussianSplats s = ReadSplatsPly(p.string());
  ASSERT_EQ(s.size(), 2u);
  EXPECT_EQ(s.sh_degree, 0);
  EXPECT_FLOAT_EQ(s.positions[3], 101.5f);
  EXPECT_FLOAT_EQ(s.positions[4], -2.0f);
  EXPECT_FLOAT_EQ(s.positions[5], 3.25f);
  EXPECT_FLOAT_EQ(s.sh[3 + 2], 1.3f);
  EXPECT_FLOAT_EQ(s.opacity_logit[1], -1.0f);
  EXPECT_FLOAT_EQ(s.log_scales[3 + 2], -5.0f);
  EXPECT_FLOAT_EQ(s.rotations[4 + 3], 0.5f);
  // One byte short of the extra element: truncated, found before any allocation.
  WriteText(p, h + body.substr(0, body.size() - 1));
  EXPECT_THAT(BadInputMessage([&] { ReadSplatsPly(p.string()); }), HasSubstr("truncated"));
}

}  // namespace
}  // namespace geoalign
