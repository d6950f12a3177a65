// The bad-input table of docs/reference.md for `register` and `render`, as a
// user meets it: the documented exit code, an `error:` line naming the file
// or flag, and no input overwritten (issue 17).
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "core/error.h"
#include "georef/raster.h"
#include "register/image_util.h"
#include "register/memory_raster.h"
#include "register/query_image.h"
#include "tests/cli_runner.h"
#include "tests/tiff_bytes.h"

namespace geoalign {
namespace {

namespace fs = std::filesystem;

fs::path TmpDir(const std::string& name) {
  const fs::path d = fs::path(GEOALIGN_TEST_TMP_DIR) / ("bad_input_" + name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

std::string Slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

void ExpectError(const CliResult& r, int code, const std::string& fragment) {
  EXPECT_EQ(r.code, code) << r.out;
  EXPECT_NE(r.out.find("error: "), std::string::npos) << r.out;
  EXPECT_NE(r.out.find(fragment), std::string::npos) << r.out;
}

// A PNG whose header declares `w` x `h` (a valid signature and IHDR, no pixels).
void WritePngHeader(const fs::path& p, uint32_t w, uint32_t h) {
  std::string s = "\x89PNG\r\n\x1a\n";
  s += std::string("\0\0\0\x0dIHDR", 8);
  for (uint32_t v : {w, h}) {
    for (int k = 3; k >= 0; --k) s.push_back(static_cast<char>((v >> (8 * k)) & 0xFF));
  }
  s += std::string("\x08\x02\0\0\0\0\0\0\0", 9);
  std::ofstream(p, std::ios::binary) << s;
}

TEST(BadInputCli, RegisterRefusesBadHintsHugeQueriesAndOverwritingItsInputs) {
  const fs::path d = TmpDir("register");
  const cv::Mat texture = ProceduralTexture(400, 400, 5);
  cv::imwrite((d / "query.png").string(), texture(cv::Rect(0, 0, 200, 200)));
  GeoTransform gt = {500000, 1, 0, 4000000, 0, -1};
  WriteGeoTiff((d / "sat.tif").string(), ImageU8FromMat(texture), gt, "EPSG:32633");
  const std::string sat_bytes = Slurp(d / "sat.tif");
  const std::string base = "register --quiet --query " + (d / "query.png").string() +
                           " --satellite " + (d / "sat.tif").string();
  ExpectError(RunCli(base + " --out " + (d / "sat.tif").string()), 2, "it would be overwritten");
  EXPECT_EQ(Slurp(d / "sat.tif"), sat_bytes) << "the satellite raster was overwritten";
  ExpectError(RunCli(base + " --out " + (d / "query.png").string()), 2, "also an input");
  const std::string out = " --out " + (d / "REG.json").string();
  ExpectError(RunCli(base + out + " --prior-lat 200 --prior-lon 0"), 2, "--prior-lat");
  ExpectError(RunCli(base + out + " --prior-lat 10 --prior-lon 500"), 2, "--prior-lon");
  ExpectError(RunCli(base + out + " --prior-lat 36 --prior-lon 15 --prior-radius-m 1e12"), 2,
              "--prior-radius-m");
  ExpectError(RunCli(base + out + " --prior-lat 36 --prior-lon 15 --prior-radius-m inf"), 2,
              "--prior-radius-m");
  std::ofstream(d / "a_file") << "x";
  ExpectError(RunCli(base + " --out " + (d / "a_file" / "REG.json").string()), 3, "a_file");
  // 30000 x 30000 declared in a tiny file: refused before decoding, naming it.
  WritePngHeader(d / "huge.png", 30000, 30000);
  ExpectError(RunCli("register --quiet --query " + (d / "huge.png").string() + " --satellite " +
                     (d / "sat.tif").string() + out),
              3, "huge.png: the image declares 30000 x 30000 pixels");
  // A 5000 x 1 strip: exit 3 naming it (it used to stop on an OpenCV assertion, exit 1).
  cv::imwrite((d / "strip.png").string(), cv::Mat(1, 5000, CV_8UC3, cv::Scalar(90, 120, 60)));
  ExpectError(RunCli("register --quiet --query " + (d / "strip.png").string() + " --satellite " +
                     (d / "sat.tif").string() + out),
              3, "strip.png: the image is 5000 x 1 pixels");
  EXPECT_FALSE(fs::exists(d / "REG.json"));
}

TEST(BadInputCli, RenderCapsItsSizeAndRefusesImpossiblePlyCounts) {
  const fs::path d = TmpDir("render");
  std::string ply =
      "ply\nformat binary_little_endian 1.0\nelement vertex 100000000000\nproperty float x\n"
      "property float y\nproperty float z\nproperty uchar red\nproperty uchar green\n"
      "property uchar blue\nend_header\n";
  ply.append(15000, '\0');
  std::ofstream(d / "liar.ply", std::ios::binary) << ply;
  const std::string out = " --out " + (d / "o.png").string();
  ExpectError(RunCli("render --points " + (d / "liar.ply").string() + out), 3,
              "liar.ply: truncated data: element 'vertex' declares 100000000000 rows");
  std::ofstream(d / "ok.ply") << "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"
                                 "property float y\nproperty float z\nend_header\n0 0 0\n1 0 0\n"
                                 "0 1 0\n";
  const std::string points = "render --points " + (d / "ok.ply").string();
  ExpectError(RunCli(points + " --width 200000 --height 100" + out), 2, "at most 16384");
  ExpectError(RunCli(points + " --gsd 0" + out), 2, "--gsd");
  ExpectError(RunCli(points + " --out " + (d / "ok.ply").string()), 2, "it would be overwritten");
  EXPECT_FALSE(fs::exists(d / "o.png"));
}

TEST(BadInputCli, EmptySplatsPointsAndMeshesAreTreatedAlike) {
  // An empty PLY is not corrupt: without a view there is no extent to cover
  // (exit 2 naming the flags to give); with one, the background.
  const fs::path d = TmpDir("empty");
  const std::string xyz = "property float x\nproperty float y\nproperty float z\n";
  std::ofstream(d / "points.ply") << "ply\nformat ascii 1.0\nelement vertex 0\n" + xyz +
                                         "end_header\n";
  std::ofstream(d / "mesh.ply") << "ply\nformat ascii 1.0\nelement vertex 0\n" + xyz +
                                       "element face 0\nproperty list uchar int vertex_indices\n"
                                       "end_header\n";
  std::string splat = "ply\nformat ascii 1.0\nelement vertex 0\n" + xyz;
  for (const char* p : {"f_dc_0", "f_dc_1", "f_dc_2", "opacity", "scale_0", "scale_1", "scale_2",
                        "rot_0", "rot_1", "rot_2", "rot_3"}) {
    splat += std::string("property float ") + p + "\n";
  }
  std::ofstream(d / "splats.ply") << splat + "end_header\n";
  for (const char* kind : {"points", "mesh", "splats"}) {
    const std::string base = std::string("render --") + kind + " " +
                             (d / (std::string(kind) + ".ply")).string() + " --out " +
                             (d / (std::string(kind) + ".png")).string();
    ExpectError(RunCli(base), 2, "no XY extent");
    const CliResult r = RunCli(base + " --center 0,0 --gsd 1 --width 8 --height 8");
    EXPECT_EQ(r.code, 0) << kind << ": " << r.out;
  }
}

TEST(BadInputCli, LoadQueryImageChecksTheDeclaredSizeBeforeDecoding) {
  const fs::path d = TmpDir("query_image");
  WritePngHeader(d / "nadir.png", 30000, 30000);
  try {
    LoadQueryImage((d / "nadir.png").string());
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kBadInput);
    EXPECT_NE(std::string(e.what()).find("nadir.png: the image declares 30000 x 30000 pixels"),
              std::string::npos)
        << e.what();
  }
}

TEST(BadInputCli, AQueryOpenCvRefusesPastItsDecoderIsBadInputNamingIt) {
  // 2000000 x 1 is within geoalign's budget, but wider than OpenCV's 2^20:
  // imread throws past its decoder (this escaped as exit 1).
  const fs::path d = TmpDir("query_wide");
  const fs::path wide = d / "wide.tif";
  std::ofstream(wide, std::ios::binary) << testing::TiffBytes(true, 2000000, 1);
  try {
    LoadQueryImage(wide.string());
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kBadInput);
    EXPECT_NE(std::string(e.what()).find("wide.tif: cannot read the image"), std::string::npos)
        << e.what();
    EXPECT_EQ(std::string(e.what()).find('\n'), std::string::npos) << "not one line";
  }
  // A PGM named .png is not handed to OpenCV's PGM decoder.
  std::ofstream(d / "grey.png", std::ios::binary) << "P5\n4 4\n255\n" << std::string(16, 'x');
  ExpectError(RunCli("register --quiet --query " + (d / "grey.png").string() + " --satellite " +
                     wide.string() + " --out " + (d / "REG.json").string()),
              3, "grey.png: not a PNG, JPEG or TIFF image");
}

TEST(BadInputCli, RunChecksTheSatelliteBeforeReconstructing) {
  const fs::path d = TmpDir("run_satellite");
  fs::create_directories(d / "images");
  const cv::Mat texture = ProceduralTexture(640, 480, 3);
  for (int i = 0; i < 3; ++i) {
    cv::imwrite((d / "images" / ("p" + std::to_string(i) + ".jpg")).string(), texture);
  }
  std::ofstream(d / "plain.tif") << "not a raster";
  cv::imwrite((d / "nogeo.png").string(), texture);  // readable, no geotransform nor CRS
  for (const char* sat : {"plain.tif", "nogeo.png", "missing.tif"}) {
    const fs::path ws = d / (std::string("ws_") + sat);
    const CliResult r = RunCli("run --quiet --images " + (d / "images").string() + " --satellite " +
                               (d / sat).string() + " --out " + ws.string());
    ExpectError(r, 3, sat);
    EXPECT_FALSE(fs::exists(ws / "colmap")) << sat << ": COLMAP ran first";
    EXPECT_FALSE(fs::exists(ws / "reconstruct.json")) << sat << ": reconstruct ran first";
  }
}

}  // namespace
}  // namespace geoalign
