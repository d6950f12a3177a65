// COLMAP model I/O: round trips (bin and txt) on synthetic models and on a
// model COLMAP itself wrote, checked against COLMAP's model_converter and
// model_analyzer.
#include "reconstruct/colmap_model.h"

#include <algorithm>
#include <cstdio>
#include <random>
#include <regex>

#include <gtest/gtest.h>

#include "core/error.h"
#include "core/file_util.h"
#include "test_support.h"
#include "tests/shell_run.h"

namespace geoalign {
namespace {
namespace fs = std::filesystem;
using testing::Brighton;

ColmapModel SmallModel() {
  ColmapModel m;
  Camera c1;
  c1.camera_id = 1;
  c1.model = CameraModelId::kSimpleRadial;
  c1.width = 4000;
  c1.height = 2250;
  c1.params = {2801.1234417505502, 2000, 1125, 0.010496510964258838};
  Camera c2;
  c2.camera_id = 7;
  c2.model = CameraModelId::kOpenCV;
  c2.width = 640;
  c2.height = 480;
  c2.params = {500.5, 501.25, 320.1, 239.9, -0.1, 0.01, 1e-4, -2e-4};
  m.cameras = {c1, c2};
  for (uint32_t id : {3u, 1u, 2u}) {
    ColmapImage im;
    im.image_id = id;
    im.camera_id = id == 2 ? 7 : 1;
    im.name = "DJI_00" + std::to_string(id) + (id == 1 ? " copy.JPG" : ".JPG");
    im.cam_from_world = Rigid3(
        Eigen::Quaterniond(Eigen::AngleAxisd(0.1 * id, Eigen::Vector3d(1, 2, 3).normalized())),
        Eigen::Vector3d(0.1 * id, -1.0 / 3.0, 2.0 + id));
    for (int k = 0; k < 4; ++k) {
      ColmapPoint2D p;
      p.xy = Eigen::Vector2d(10.0 * k + 0.123456789012345, 20.0 * k + 1.0 / 7.0);
      im.points2D.push_back(p);
    }
    m.images.push_back(im);
  }
  // Image 3 has no 2D points at all (an empty second line in images.txt).
  m.images[0].points2D.clear();
  for (uint64_t pid : {5u, 9u}) {
    ColmapPoint3D p;
    p.point3D_id = pid;
    p.xyz = Eigen::Vector3d(1.0 / 3.0 * pid, -2.5, 1e-7 * pid);
    p.rgb = Eigen::Matrix<uint8_t, 3, 1>(255, pid, 0);
    p.error = 0.47991645706131764;
    const uint32_t idx = pid == 5 ? 0 : 3;
    p.track = {{1, idx}, {2, idx}};
    m.images[1].points2D[idx].point3D_id = static_cast<int64_t>(pid);
    m.images[2].points2D[idx].point3D_id = static_cast<int64_t>(pid);
    m.points.push_back(p);
  }
  return m;
}

void ExpectSameModel(const ColmapModel& a, const ColmapModel& b) {
  ASSERT_EQ(a.cameras.size(), b.cameras.size());
  for (size_t i = 0; i < a.cameras.size(); ++i) {
    EXPECT_EQ(a.cameras[i].camera_id, b.cameras[i].camera_id);
    EXPECT_EQ(a.cameras[i].model, b.cameras[i].model);
    EXPECT_EQ(a.cameras[i].width, b.cameras[i].width);
    EXPECT_EQ(a.cameras[i].height, b.cameras[i].height);
    EXPECT_EQ(a.cameras[i].params, b.cameras[i].params);
  }
  ASSERT_EQ(a.images.size(), b.images.size());
  for (size_t i = 0; i < a.images.size(); ++i) {
    const auto &x = a.images[i], &y = b.images[i];
    EXPECT_EQ(x.image_id, y.image_id);
    EXPECT_EQ(x.name, y.name);
    EXPECT_EQ(x.camera_id, y.camera_id);
    EXPECT_EQ(x.cam_from_world.rotation.coeffs(), y.cam_from_world.rotation.coeffs());
    EXPECT_EQ(x.cam_from_world.translation, y.cam_from_world.translation);
    ASSERT_EQ(x.points2D.size(), y.points2D.size());
    for (size_t k = 0; k < x.points2D.size(); ++k) {
      EXPECT_EQ(x.points2D[k].xy, y.points2D[k].xy);
      EXPECT_EQ(x.points2D[k].point3D_id, y.points2D[k].point3D_id);
    }
  }
  ASSERT_EQ(a.points.size(), b.points.size());
  for (size_t i = 0; i < a.points.size(); ++i) {
    EXPECT_EQ(a.points[i].point3D_id, b.points[i].point3D_id);
    EXPECT_EQ(a.points[i].xyz, b.points[i].xyz);
    EXPECT_EQ(a.points[i].rgb, b.points[i].rgb);
    EXPECT_EQ(a.points[i].error, b.points[i].error);
    ASSERT_EQ(a.points[i].track.size(), b.points[i].track.size());
    for (size_t k = 0; k < a.points[i].track.size(); ++k) {
      EXPECT_EQ(a.points[i].track[k].image_id, b.points[i].track[k].image_id);
      EXPECT_EQ(a.points[i].track[k].point2D_idx, b.points[i].track[k].point2D_idx);
    }
  }
}

// The same model with cameras, images and points sorted by id (COLMAP's
// model_converter writes them in hash-map order, not the .bin's).
ColmapModel SortedById(ColmapModel m) {
  std::sort(m.cameras.begin(), m.cameras.end(),
            [](const Camera& a, const Camera& b) { return a.camera_id < b.camera_id; });
  std::sort(m.images.begin(), m.images.end(),
            [](const ColmapImage& a, const ColmapImage& b) { return a.image_id < b.image_id; });
  std::sort(m.points.begin(), m.points.end(), [](const ColmapPoint3D& a, const ColmapPoint3D& b) {
    return a.point3D_id < b.point3D_id;
  });
  return m;
}

std::string RunShell(const std::string& cmd, int* code) {
  const testing::ShellResult r = testing::RunShell(cmd);
  *code = r.code;
  return r.out;
}

std::string Quote(const fs::path& p) { return "'" + p.string() + "'"; }

// "Images: 18" etc. from `colmap model_analyzer`.
long AnalyzerField(const std::string& out, const std::string& field) {
  std::smatch m;
  if (!std::regex_search(out, m, std::regex(field + R"(:\s+(\d+))"))) return -1;
  return std::stol(m[1]);
}

TEST(ColmapModel, SyntheticModelRoundTripsThroughBinaryAndText) {
  const ColmapModel model = SmallModel();
  std::string error;
  ASSERT_TRUE(model.IsConsistent(&error)) << error;
  const fs::path dir = testing::FreshTmp("model_roundtrip");
  WriteColmapModelBinary(model, dir / "bin");
  WriteColmapModelText(model, dir / "txt");
  EXPECT_EQ(DetectColmapModelFormat(dir / "bin"), ColmapModelFormat::kBinary);
  EXPECT_EQ(DetectColmapModelFormat(dir / "txt"), ColmapModelFormat::kText);
  ExpectSameModel(model, ReadColmapModel(dir / "bin"));
  ExpectSameModel(model, ReadColmapModel(dir / "txt"));  // precision 17: exact
  // txt -> bin gives the same bytes as writing bin directly.
  WriteColmapModelBinary(ReadColmapModelText(dir / "txt"), dir / "bin2");
  for (const char* f : {"cameras.bin", "images.bin", "points3D.bin"}) {
    EXPECT_EQ(ReadFileToString(dir / "bin" / f), ReadFileToString(dir / "bin2" / f)) << f;
  }
  EXPECT_EQ(model.NumObservations(), 4u);
  EXPECT_DOUBLE_EQ(model.MeanTrackLength(), 2.0);
}

// A unit quaternion whose normalization again moves its last bits (COLMAP
// stores such ones) is read back bit for bit; one that is not unit is
// normalized.
TEST(ColmapModel, UnitQuaternionsAreReadBitForBit) {
  std::mt19937 rng(3);
  std::normal_distribution<double> g;
  Eigen::Quaterniond q;
  bool found = false;
  for (int i = 0; i < 10000 && !found; ++i) {
    q = Eigen::Quaterniond(g(rng), g(rng), g(rng), g(rng)).normalized();
    found = q.normalized().coeffs() != q.coeffs();
  }
  ASSERT_TRUE(found);
  ColmapModel model = SmallModel();
  model.images[0].cam_from_world.rotation = q;
  model.images[1].cam_from_world.rotation = Eigen::Quaterniond(2, 0, 0, 0);  // not unit
  const fs::path dir = testing::FreshTmp("model_unit_quaternions");
  WriteColmapModelBinary(model, dir / "bin");
  WriteColmapModelText(model, dir / "txt");
  for (const char* format : {"bin", "txt"}) {
    const ColmapModel back = ReadColmapModel(dir / format);
    EXPECT_EQ(back.images[0].cam_from_world.rotation.coeffs(), q.coeffs()) << format;
    EXPECT_EQ(back.images[1].cam_from_world.rotation.coeffs(),
              Eigen::Quaterniond::Identity().coeffs())
        << format;
  }
}

TEST(ColmapModel, TransformKeepsEveryProjection) {
  ColmapModel model = SmallModel();
  const ColmapModel before = model;
  const Sim3 new_from_old(
      2.5, Eigen::Quaterniond(Eigen::AngleAxisd(0.7, Eigen::Vector3d(0.3, -1, 0.2).normalized())),
      Eigen::Vector3d(10, -4, 3));
  model.Transform(new_from_old);
  for (size_t i = 0; i < model.images.size(); ++i) {
    const Camera& cam = *model.FindCamera(model.images[i].camera_id);
    for (size_t k = 0; k < model.points.size(); ++k) {
      const Eigen::Vector3d a = before.images[i].cam_from_world * before.points[k].xyz;
      const Eigen::Vector3d b = model.images[i].cam_from_world * model.points[k].xyz;
      // Same ray, camera frame scaled by s.
      EXPECT_LT((b - 2.5 * a).norm(), 1e-9);
      if (a.z() > 0) {
        EXPECT_LT((ImgFromCam(cam, a) - ImgFromCam(cam, b)).norm(), 1e-9);
      }
    }
    const Eigen::Vector3d c_old = before.images[i].ProjectionCenter();
    EXPECT_LT((model.images[i].ProjectionCenter() - new_from_old * c_old).norm(), 1e-9);
  }
}

TEST(ColmapModel, CorruptFilesAreBadInputNamingTheFile) {
  const fs::path dir = testing::FreshTmp("model_corrupt");
  WriteColmapModelBinary(SmallModel(), dir);
  const std::string images = ReadFileToString(dir / "images.bin");
  WriteFileAtomic(dir / "images.bin", images.substr(0, images.size() - 5));
  try {
    ReadColmapModel(dir);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kBadInput);
    EXPECT_NE(std::string(e.what()).find("images.bin"), std::string::npos) << e.what();
  }
  // A huge count in a header must not allocate.
  std::string cams = ReadFileToString(dir / "cameras.bin");
  cams[7] = '\x7f';
  WriteFileAtomic(dir / "cameras.bin", cams);
  EXPECT_THROW(ReadColmapModelBinary(dir), Error);
  EXPECT_THROW(ReadColmapModel(dir / "nothing-here"), Error);
  // Text: a bad camera model name names the file and line.
  const fs::path txt = testing::FreshTmp("model_corrupt_txt");
  WriteColmapModelText(SmallModel(), txt);
  WriteFileAtomic(txt / "cameras.txt", "1 FISHEYE_XYZ 10 10 1 2 3\n");
  try {
    ReadColmapModelText(txt);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("cameras.txt: line 1"), std::string::npos) << e.what();
  }
}

TEST(ColmapModel, InconsistentTrackIsRejected) {
  ColmapModel model = SmallModel();
  model.points[0].track[0].point2D_idx = 2;
  std::string error;
  EXPECT_FALSE(model.IsConsistent(&error));
  EXPECT_NE(error.find("track"), std::string::npos);
}

// A model COLMAP wrote (the brighton reconstruction's sparse/0).
TEST(ColmapModel, ColmapWrittenModelRoundTripsByteForByte) {
  GEOALIGN_REQUIRE_BRIGHTON();
  const auto& run = Brighton();
  const std::string chosen_path = [&] {
    for (const auto& m : run.report["models"]) {
      if (m["chosen"].get<bool>()) return m["path"].get<std::string>();
    }
    return std::string();
  }();
  ASSERT_FALSE(chosen_path.empty());
  const fs::path colmap_dir(chosen_path);
  const ColmapModel model = ReadColmapModel(colmap_dir);
  EXPECT_GE(model.images.size(), 16u);
  const fs::path out = testing::FreshTmp("model_colmap_written");
  WriteColmapModelBinary(model, out / "bin");
  for (const char* f : {"cameras.bin", "images.bin", "points3D.bin"}) {
    EXPECT_EQ(ReadFileToString(colmap_dir / f), ReadFileToString(out / "bin" / f)) << f;
  }
  // Text: ours against COLMAP's own model_converter output, byte for byte
  // (in COLMAP's order, which we keep when reading its text), and by value.
  WriteColmapModelText(model, out / "txt");
  fs::create_directories(out / "colmap_txt");
  int code = 0;
  const std::string conv =
      RunShell("colmap model_converter --input_path " + Quote(colmap_dir) + " --output_path " +
                   Quote(out / "colmap_txt") + " --output_type TXT",
               &code);
  ASSERT_EQ(code, 0) << conv;
  const ColmapModel from_colmap_text = ReadColmapModelText(out / "colmap_txt");
  WriteColmapModelText(from_colmap_text, out / "txt_again");
  for (const char* f : {"cameras.txt", "images.txt", "points3D.txt"}) {
    EXPECT_TRUE(ReadFileToString(out / "colmap_txt" / f) == ReadFileToString(out / "txt_again" / f))
        << f;
  }
  ExpectSameModel(SortedById(model), SortedById(from_colmap_text));
  // COLMAP reads our text back into the original bytes.
  fs::create_directories(out / "colmap_bin");
  RunShell("colmap model_converter --input_path " + Quote(out / "txt") + " --output_path " +
               Quote(out / "colmap_bin") + " --output_type BIN",
           &code);
  ASSERT_EQ(code, 0);
  ExpectSameModel(SortedById(model), SortedById(ReadColmapModelBinary(out / "colmap_bin")));
}

TEST(ColmapModel, CountsAgreeWithColmapModelAnalyzer) {
  GEOALIGN_REQUIRE_BRIGHTON();
  // The levelled model is written only by us: COLMAP must read it and count
  // what we count.
  const fs::path dir = Brighton().workspace / "model_leveled";
  const ColmapModel model = ReadColmapModel(dir);
  int code = 0;
  const std::string out = RunShell("colmap model_analyzer --path " + Quote(dir), &code);
  ASSERT_EQ(code, 0) << out;
  EXPECT_EQ(AnalyzerField(out, "Cameras"), static_cast<long>(model.cameras.size())) << out;
  EXPECT_EQ(AnalyzerField(out, "Registered images"), static_cast<long>(model.images.size()));
  EXPECT_EQ(AnalyzerField(out, "Points"), static_cast<long>(model.points.size()));
  EXPECT_EQ(AnalyzerField(out, "Observations"), static_cast<long>(model.NumObservations()));
}

}  // namespace
}  // namespace geoalign
