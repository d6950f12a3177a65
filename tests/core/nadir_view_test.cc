// core/nadir_view.h (the one nadir-view type and its nadir.json), the
// Sim3/Sim2 JSON helpers, the Sim2 lift about Z, Stopwatch and ThrowIfInvalid.
#include "core/nadir_view.h"

#include <cmath>
#include <filesystem>
#include <functional>

#include <gtest/gtest.h>

#include "core/error.h"
#include "core/file_util.h"
#include "core/json_io.h"
#include "core/options.h"
#include "core/timer.h"
#include "core/transforms.h"
#include "tests/expect_bad_input.h"

namespace geoalign {
namespace {

namespace fs = std::filesystem;

fs::path TmpDir(const std::string& name) {
  const fs::path dir = fs::path(GEOALIGN_TEST_TMP_DIR) / ("nadir_view_" + name);
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

using testing::ExpectBadInput;

TEST(NadirViewJson, RoundTripsWithFrameAndSource) {
  NadirView v;
  v.center = Eigen::Vector2d(5, -3);
  v.gsd = 0.2;
  v.width = 320;
  v.height = 240;
  const std::string path = (TmpDir("round_trip") / "nadir.json").string();
  WriteNadirViewJson(path, v, "leveled", "points");
  const Json j = ReadJsonFile(path);
  // The sampling of contract.md, as a list of rows.
  EXPECT_DOUBLE_EQ(j["model_from_pixel"][0][0].get<double>(), 0.2);
  EXPECT_DOUBLE_EQ(j["model_from_pixel"][0][2].get<double>(), 5 - 32 + 0.1);
  EXPECT_DOUBLE_EQ(j["model_from_pixel"][1][1].get<double>(), -0.2);
  EXPECT_DOUBLE_EQ(j["model_from_pixel"][1][2].get<double>(), -3 + 24 - 0.1);
  std::string frame, source;
  const NadirView r = ReadNadirViewJson(path, &frame, &source);
  EXPECT_EQ(r.center, v.center);
  EXPECT_EQ(r.gsd, v.gsd);
  EXPECT_EQ(r.width, v.width);
  EXPECT_EQ(r.height, v.height);
  EXPECT_EQ(frame, "leveled");
  EXPECT_EQ(source, "points");
  EXPECT_EQ(r.ModelFromPixelMatrix(), v.ModelFromPixelMatrix());
  const Eigen::Vector2d px(17.25, 3.5);
  EXPECT_LT((r.PixelFromModel(r.ModelFromPixel(px)) - px).norm(), 1e-12);
}

// (Moved from tests/georef when georef stopped reading nadir.json itself.)
TEST(NadirViewJson, BadFilesAreBadInputNamingTheFile) {
  const fs::path dir = TmpDir("bad");
  const std::string nadir = (dir / "nadir.json").string();
  WriteFileAtomic(nadir, R"({"center": [0, 0], "gsd": 0.1, "width": 10, "height": 10})");
  ExpectBadInput([&] { ReadNadirViewJson(nadir); }, nadir, "model_from_pixel");
  const std::string other = (dir / "other.json").string();
  WriteFileAtomic(other, R"({"center": [0, 0], "gsd": 0.1, "width": 10, "height": 10,
                            "model_from_pixel": [[0.2, 0, 0], [0, -0.2, 0]]})");
  ExpectBadInput([&] { ReadNadirViewJson(other); }, other, "model_from_pixel");
  const std::string zero = (dir / "zero.json").string();
  WriteFileAtomic(zero, R"({"center": [0, 0], "gsd": 0, "width": 10, "height": 10})");
  ExpectBadInput([&] { ReadNadirViewJson(zero); }, zero, "gsd");
}

TEST(TransformJson, Sim3AndSim2RoundTrip) {
  const Sim3 s(2.5,
               Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized())),
               Eigen::Vector3d(1, -2, 3));
  const Sim3 r = Sim3FromJson(JsonFromSim3(s), "s");
  EXPECT_NEAR(r.scale, 2.5, 1e-12);
  EXPECT_LT((r.translation - s.translation).norm(), 1e-12);
  EXPECT_LT(r.rotation.angularDistance(s.rotation), 1e-12);
  EXPECT_THROW(Sim3FromJson(Json::object(), "s"), std::invalid_argument);
  const Sim2 t(0.5, 1.0, Eigen::Vector2d(3, 4));
  const Sim2 u = Sim2FromJson(JsonFromSim2(t), "t");
  EXPECT_NEAR(u.scale, 0.5, 1e-12);
  EXPECT_NEAR(u.angle_rad, 1.0, 1e-12);
  EXPECT_LT((u.translation - t.translation).norm(), 1e-12);
}

TEST(Sim3FromSim2AboutZ, LiftsTheXYPlaneLiterally) {
  const Sim2 s(2.0, M_PI / 2, Eigen::Vector2d(10, 20));
  const Sim3 l = Sim3FromSim2AboutZ(s, 5.0);
  // (1, 0, 1) -> 2 * (0, 1, 1) + (10, 20, 5).
  EXPECT_LT((l * Eigen::Vector3d(1, 0, 1) - Eigen::Vector3d(10, 22, 7)).norm(), 1e-12);
  const Eigen::Vector2d xy(3, -1);
  EXPECT_LT(((l * Eigen::Vector3d(xy.x(), xy.y(), 0)).head<2>() - s * xy).norm(), 1e-12);
}

struct Checked {
  bool ok = true;
  bool IsValid(std::string* error) const { return ok || (*error = "not ok", false); }
};

TEST(ThrowIfInvalid, IsAUsageErrorNamingWhat) {
  EXPECT_NO_THROW(ThrowIfInvalid(Checked{}, "thing"));
  try {
    ThrowIfInvalid(Checked{false}, "thing options");
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kUsage);
    EXPECT_EQ(std::string(e.what()), "thing options: not ok");
  }
}

TEST(Stopwatch, CountsUpFromZero) {
  Stopwatch w;
  const double a = w.Seconds();
  EXPECT_GE(a, 0.0);
  EXPECT_GE(w.Seconds(), a);
  w.Restart();
  EXPECT_LT(w.Seconds(), 1.0);
}

}  // namespace
}  // namespace geoalign

namespace geoalign {
namespace {

// A render's PNG and JSON are two files: a JSON beside the PNG of another
// render (a kill between the two writes) is told by the PNG's size and hash.
TEST(NadirImage, TheJsonOfAnotherRendersPngIsTold) {
  const std::filesystem::path dir = std::filesystem::path(GEOALIGN_TEST_TMP_DIR) / "nadir_image";
  std::filesystem::create_directories(dir);
  const std::string png = (dir / "n.png").string(), json_path = (dir / "n.json").string();
  NadirView v;
  v.width = 4;
  v.height = 3;
  WriteFileAtomic(png, "the first render's bytes");
  Json json = JsonFromNadirView(v, "leveled", "points");
  json["image"] = NadirImageJson(png);
  WriteJsonFileAtomic(json_path, json);
  std::string why;
  EXPECT_TRUE(NadirImageMatches(json, png, &why)) << why;
  EXPECT_NO_THROW(CheckNadirImageMatches(json_path, png));
  // The next render's PNG (other size), then one of the same size.
  WriteFileAtomic(png, "the second render's bytes, longer");
  EXPECT_FALSE(NadirImageMatches(json, png, &why));
  EXPECT_NE(why.find("bytes"), std::string::npos) << why;
  geoalign::testing::ExpectBadInput([&] { CheckNadirImageMatches(json_path, png); }, png,
                                    "interrupted between its two files");
  WriteFileAtomic(png, "the first render's bytez");
  EXPECT_FALSE(NadirImageMatches(json, png, &why));
  // Back to the first: they match again.
  WriteFileAtomic(png, "the first render's bytes");
  EXPECT_TRUE(NadirImageMatches(json, png, &why)) << why;
  // A JSON written before the block existed is taken as it is.
  EXPECT_TRUE(NadirImageMatches(JsonFromNadirView(v), png, &why));
  std::filesystem::remove(png);
  EXPECT_FALSE(NadirImageMatches(json, png, &why));
  EXPECT_EQ(why, "missing");
}

}  // namespace
}  // namespace geoalign
