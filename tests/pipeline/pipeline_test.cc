// The whole pipeline end to end on the `test` synth survey (known truth):
// run, rerun (every stage skipped), a run killed mid-stage and resumed,
// batch with a corrupt flight, merge of two overlapping flights.
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <thread>

#include <gtest/gtest.h>

#include "core/json_io.h"
#include "core/nadir_view.h"
#include "georef/export.h"
#include "georef/geodesy.h"
#include "georef/raster.h"
#include "reconstruct/colmap_model.h"
#include "synth/model_truth.h"
#include "tests/cli_runner.h"
#include "tests/pipeline/chromium.h"
#include "tests/pipeline/pipeline_fixture.h"

namespace geoalign {
namespace {

namespace fs = std::filesystem;

using Result = CliResult;

std::vector<GeolocatedCamera> ReadCameras(const fs::path& p) { return ReadCamerasCsv(p.string()); }

// Horizontal camera errors (m) against truth.json, sorted.
std::vector<double> HorizontalErrors(const fs::path& cameras_csv, const fs::path& truth_json) {
  const Json truth = ReadJsonFile(truth_json);
  const LocalEnu enu(truth["origin"]["lat"].get<double>(), truth["origin"]["lon"].get<double>(), 0);
  std::vector<double> errors;
  for (const auto& c : ReadCameras(cameras_csv)) {
    for (const auto& t : truth["images"]) {
      if (t["name"] != c.image) continue;
      const Eigen::Vector3d a = enu.EnuFromWgs84(c.lat, c.lon, 0);
      const Eigen::Vector3d b = enu.EnuFromWgs84(t["lat"].get<double>(), t["lon"].get<double>(), 0);
      errors.push_back((a - b).head<2>().norm());
    }
  }
  std::sort(errors.begin(), errors.end());
  return errors;
}

TEST_F(Pipeline, RunGeoreferencesTheTestSurvey) {
  ASSERT_EQ(run_.code, 0) << run_.out;
  for (const char* f : {"cameras.csv", "cameras.geojson", "footprint.geojson", "ortho.tif",
                        "model_geo.ply", "report.json", "report.html", "overlay.jpg"}) {
    EXPECT_TRUE(fs::exists(Ws() / "outputs" / f)) << f;
  }
  EXPECT_TRUE(fs::exists(Ws() / "georef.json"));
  const Json truth = ReadJsonFile(Survey() / "truth.json");
  const size_t num_photos = truth["images"].size();
  const std::vector<double> err =
      HorizontalErrors(Ws() / "outputs" / "cameras.csv", Survey() / "truth.json");
  ASSERT_GE(err.size(), static_cast<size_t>(std::ceil(0.9 * num_photos)));
  const double median = err[err.size() / 2];
  const double p90 = err[std::min(err.size() - 1, static_cast<size_t>(0.9 * err.size()))];
  std::printf(
      "pipeline: %zu/%zu photos georeferenced, horizontal error median %.2f m, p90 %.2f m, max "
      "%.2f m, %.0f s\n",
      err.size(), num_photos, median, p90, err.back(), run_time_s_);
  EXPECT_LE(median, 2.0);
  EXPECT_LE(p90, 4.0);
  // The photos' leans measure the cameras' spread over the ground
  // (georef/nadir_spread.h): within 3 of their sigmas of the truth's.
  const Json georef = ReadJsonFile(Ws() / "georef.json");
  const Json& leans = georef["uncertainty"]["camera_spread_nadir"];
  ASSERT_EQ(leans["status"], "ok") << leans.dump();
  const double true_spread =
      CompareModelWithTruth(ReadColmapModel(Ws() / "model"), truth).spread_error_rel;
  const double measured = leans["spread_rel"].get<double>();
  const double sigma = leans["spread_sigma_rel"].get<double>();
  std::printf("pipeline: spread from the leans %+.2f%% (sigma %.2f%%), true %+.2f%%\n",
              100 * measured, 100 * sigma, 100 * true_spread);
  EXPECT_LT(std::abs(measured - true_spread), 3.0 * sigma);
  EXPECT_LT(sigma, 0.03);
  const Json report = ReadJsonFile(Ws() / "outputs" / "report.json");
  EXPECT_EQ(report["status"], "ok");
  EXPECT_EQ(report["summary"]["photos_georeferenced"].get<int>(), static_cast<int>(err.size()));
}

TEST_F(Pipeline, RerunSkipsEveryStage) {
  ASSERT_EQ(run_.code, 0) << run_.out;
  const auto t0 = std::chrono::steady_clock::now();
  const Result again = RunCli(RunArgs(Survey() / "images", Ws()));
  const double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_EQ(again.code, 0) << again.out;
  const Json report = ReadJsonFile(Ws() / "outputs" / "report.json");
  ASSERT_EQ(report["stages"].size(), 6u);
  for (const auto& s : report["stages"]) {
    EXPECT_EQ(s["status"], "skipped (up to date)") << s.dump();
  }
  EXPECT_LT(dt, run_time_s_);
}

TEST_F(Pipeline, KilledStageLeavesNoStaleGeoreferenceAndResumes) {
  ASSERT_EQ(run_.code, 0) << run_.out;
  const fs::path ws2 = Root() / "ws_killed";
  fs::remove_all(ws2);
  fs::copy(Ws(), ws2, fs::copy_options::recursive);
  // A changed registration option reruns register, georef and export; kill
  // the run as soon as registration starts.
  bool killed = false;
  RunAndSignal(RunArgs(Survey() / "images", ws2) + " --min-confidence 0.45 --json-progress",
               {"\"stage\":\"register", "\"stage\":\"search"}, SIGKILL, &killed);
  ASSERT_TRUE(killed) << "never saw the register stage start";
  EXPECT_FALSE(fs::exists(ws2 / "georef.json")) << "a stale georeference survived the rerun";
  EXPECT_FALSE(fs::exists(ws2 / "outputs" / "cameras.csv"));

  const Result resumed = RunCli(RunArgs(Survey() / "images", ws2) + " --min-confidence 0.45");
  ASSERT_EQ(resumed.code, 0) << resumed.out;
  const Json report = ReadJsonFile(ws2 / "outputs" / "report.json");
  EXPECT_EQ(report["stages"][0]["status"], "skipped (up to date)");
  EXPECT_EQ(report["stages"][1]["status"], "skipped (up to date)");
  EXPECT_EQ(report["stages"][2]["status"], "done");
  EXPECT_TRUE(fs::exists(ws2 / "outputs" / "cameras.csv"));
}

TEST_F(Pipeline, BatchWithOneCorruptFlight) {
  const fs::path survey = Root() / "batch_survey";
  fs::remove_all(survey);
  fs::create_directories(survey / "corrupt");
  fs::create_symlink(Survey() / "images", survey / "good");
  for (int i = 0; i < 4; ++i) {
    std::ofstream(survey / "corrupt" / ("IMG_" + std::to_string(i) + ".jpg"))
        << "\xff\xd8 not really a jpeg";
  }
  const fs::path out = Root() / "batch_out";
  fs::remove_all(out);
  // The good flight reuses the main workspace's results: copy it in first.
  fs::create_directories(out);
  fs::copy(Ws(), out / "good", fs::copy_options::recursive);
  const Result r = RunCli("batch --survey " + Q(survey) + " --satellite " +
                          Q(Survey() / "satellite.tif") + " --out " + Q(out));
  EXPECT_EQ(r.code, 3) << r.out;
  const Json s = ReadJsonFile(out / "summary.json");
  ASSERT_EQ(s["flights"].size(), 2u);
  EXPECT_EQ(s["flights"][0]["name"], "corrupt");
  EXPECT_EQ(s["flights"][0]["status"], "failed");
  EXPECT_EQ(s["flights"][0]["exit_code"], 3);
  EXPECT_FALSE(s["flights"][0]["reason"].get<std::string>().empty());
  EXPECT_EQ(s["flights"][1]["name"], "good");
  EXPECT_EQ(s["flights"][1]["status"], "ok") << s.dump(2);
  EXPECT_TRUE(fs::exists(out / "good" / "outputs" / "cameras.csv"));
  EXPECT_TRUE(fs::exists(out / "summary.html"));

  // summary.html in headless Chromium: every picture decoded (the satellite
  // overview beside it and the overlay thumbnail), the good flight's
  // footprint a polygon on the overview where the truth puts the flight,
  // linked to its report; the corrupt one listed as not on the map.
  ASSERT_TRUE(fs::exists(out / "summary-satellite.jpg"));
  if (ChromiumPath().empty()) GTEST_SKIP() << "chromium is not installed";
  std::ifstream in(out / "summary.html");
  const std::string html((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  int imgs = 0;
  for (size_t at = html.find("<img"); at != std::string::npos; at = html.find("<img", at + 1))
    ++imgs;
  EXPECT_EQ(imgs, 2);
  const std::string dom = DumpDom(out / "summary.html");
  ASSERT_FALSE(dom.empty()) << "chromium printed no DOM";
  EXPECT_NE(dom.find("data-images-loaded=\"" + std::to_string(imgs) + "\""), std::string::npos)
      << "not every picture decoded";
  EXPECT_NE(dom.find("id=\"overview\""), std::string::npos);
  std::smatch m;
  ASSERT_TRUE(std::regex_search(
      dom, m,
      std::regex("<a href=\"good/outputs/report.html\"><polygon class=\"footprint ok\" "
                 "data-flight=\"good\" points=\"([^\"]+)\"")))
      << "no footprint polygon for the good flight";
  EXPECT_EQ(dom.find("data-flight=\"corrupt\""), std::string::npos);
  EXPECT_NE(dom.find("<li>corrupt: <span class=\"failed\">failed</span>"), std::string::npos);
  std::istringstream points(m[1].str());
  Eigen::Vector2d centroid = Eigen::Vector2d::Zero();
  int corners = 0;
  for (std::string xy; points >> xy; ++corners) {
    centroid += Eigen::Vector2d(std::stod(xy.substr(0, xy.find(','))),
                                std::stod(xy.substr(xy.find(',') + 1)));
  }
  ASSERT_GE(corners, 3);
  centroid /= corners;
  // The flight's centre from the truth (UTM), in the overview's pixels.
  const Json truth = ReadJsonFile(Survey() / "truth.json");
  const auto raster = GeoRaster::Open((Survey() / "satellite.tif").string());
  const Json overview = ReadJsonFile(out / "summary-satellite.json");
  const double scale = overview["width"].get<double>() / raster->Width();
  const Eigen::Vector2d centre =
      (raster->PixelFromCrs({truth["origin"]["easting"].get<double>() +
                                 truth["flight"]["center_world"][0].get<double>(),
                             truth["origin"]["northing"].get<double>() +
                                 truth["flight"]["center_world"][1].get<double>()}) +
       Eigen::Vector2d(0.5, 0.5)) *
      scale;
  // 10 m at the test preset's 0.5 m pixels.
  EXPECT_LT((centroid - centre).norm(), 20 * scale)
      << "footprint centre " << centroid.transpose() << ", flight centre " << centre.transpose();
}

TEST_F(Pipeline, MergeOfTwoOverlappingFlights) {
  ASSERT_EQ(run_.code, 0) << run_.out;
  // Two flights over one world sharing a third of their photos; each is
  // reconstructed and georeferenced on its own.
  std::vector<fs::path> photos;
  for (const auto& e : fs::directory_iterator(Survey() / "images")) photos.push_back(e.path());
  std::sort(photos.begin(), photos.end());
  const size_t n = photos.size();
  const fs::path a = Root() / "flight_a", b = Root() / "flight_b";
  fs::remove_all(a);
  fs::remove_all(b);
  fs::create_directories(a);
  fs::create_directories(b);
  for (size_t i = 0; i < n; ++i) {
    if (i < n * 2 / 3) fs::create_symlink(photos[i], a / photos[i].filename());
    if (i >= n / 3) fs::create_symlink(photos[i], b / photos[i].filename());
  }
  const Result ra = RunCli(RunArgs(a, Root() / "ws_a"));
  ASSERT_EQ(ra.code, 0) << ra.out;
  const Result rb = RunCli(RunArgs(b, Root() / "ws_b"));
  ASSERT_EQ(rb.code, 0) << rb.out;
  const fs::path out = Root() / "merged";
  // Each flight's heights come from its own noisy GPS altitudes (sigma 3 m a
  // photo, ~1 m on a flight's mean), so the two differ by a metre or two
  // before refinement; --refine (ICP) is what brings them under 1 m.
  const Result m = RunCli("merge --refine --workspaces " + Q(Root() / "ws_a") + " " +
                          Q(Root() / "ws_b") + " --out " + Q(out));
  ASSERT_EQ(m.code, 0) << m.out;
  const Json mj = ReadJsonFile(out / "merge.json");
  ASSERT_EQ(mj["models"].size(), 2u);
  ASSERT_FALSE(mj["overlap_residual_m"].is_null()) << mj.dump(2);
  ASSERT_FALSE(mj["overlap_residual_before_refine_m"].is_null()) << mj.dump(2);
  std::printf("merge: overlap residual %.3f m before ICP, %.3f m after\n",
              mj["overlap_residual_before_refine_m"].get<double>(),
              mj["overlap_residual_m"].get<double>());
  EXPECT_LT(mj["overlap_residual_before_refine_m"].get<double>(), 5.0);
  EXPECT_LT(mj["overlap_residual_m"].get<double>(), 1.0);
  const auto cams = ReadCameras(out / "cameras.csv");
  EXPECT_EQ(static_cast<int>(cams.size()),
            mj["models"][0]["num_cameras"].get<int>() + mj["models"][1]["num_cameras"].get<int>());
  const std::vector<double> err = HorizontalErrors(out / "cameras.csv", Survey() / "truth.json");
  EXPECT_LE(err[err.size() / 2], 2.0);
  EXPECT_TRUE(fs::exists(out / "points.ply"));
  // The first model is not moved: its cameras are where its own cameras.csv
  // puts them (with the same correction of their spread, georef/export.h).
  const auto own = ReadCameras(Root() / "ws_a" / "outputs" / "cameras.csv");
  ASSERT_FALSE(own.empty());
  for (const GeolocatedCamera& c : own) {
    const auto it = std::find_if(cams.begin(), cams.end(),
                                 [&](const GeolocatedCamera& x) { return x.image == c.image; });
    ASSERT_NE(it, cams.end()) << c.image;
    const double north_m = (it->lat - c.lat) * 111320.0;
    const double east_m = (it->lon - c.lon) * 111320.0 * std::cos(c.lat * M_PI / 180.0);
    EXPECT_LT(std::hypot(north_m, east_m), 0.01) << c.image;
  }
  const Json ga = ReadJsonFile(Root() / "ws_a" / "georef.json");
  std::printf("merge: ws_a's camera spread correction %.4f%%\n",
              100.0 * ga["uncertainty"]["camera_spread_correction_rel"].get<double>());
}

}  // namespace
}  // namespace geoalign

namespace geoalign {
namespace {

// The DEM that `geoalign synth` writes (the bare terrain, ellipsoidal heights)
// as the vertical reference: only georef and export rerun, and the ground is
// put at the DEM's height under the render, not at the GPS altitudes'.
TEST_F(Pipeline, DemIsTheVerticalReference) {
  ASSERT_EQ(run_.code, 0) << run_.out;
  const fs::path ws = Root() / "ws_dem";
  fs::remove_all(ws);
  fs::copy(Ws(), ws, fs::copy_options::recursive);
  const Result r = RunCli(RunArgs(Survey() / "images", ws) + " --dem " + Q(Survey() / "dem.tif") +
                          " --dem-vertical ellipsoid");
  ASSERT_EQ(r.code, 0) << r.out;
  const Json report = ReadJsonFile(ws / "outputs" / "report.json");
  for (int i = 0; i < 3; ++i) EXPECT_EQ(report["stages"][i]["status"], "skipped (up to date)") << i;
  EXPECT_EQ(report["stages"][3]["stage"], "georef");
  EXPECT_EQ(report["stages"][3]["status"], "done");
  const Json georef = ReadJsonFile(ws / "georef.json");
  const Json& v = georef["vertical_reference"];
  EXPECT_EQ(v["source"], "dem") << v.dump();
  EXPECT_EQ(v["dem"]["samples"].get<int>(), 81);
  // The ground under the flight: the true terrain at the flight's centre
  // (truth.json), within the terrain's own relief under the render (the
  // median of the DEM over the footprint is not one spot of it).
  const Json truth = ReadJsonFile(Survey() / "truth.json");
  const double ground_truth = truth["vertical_datum"]["ground_height_at_origin_m"].get<double>();
  const double relief =
      v["dem"]["height_p90_m"].get<double>() - v["dem"]["height_p10_m"].get<double>();
  std::printf("dem: ground %.2f m (truth at the centre %.2f m, relief p10-p90 %.2f m)\n",
              v["ground_height_m"].get<double>(), ground_truth, relief);
  EXPECT_NEAR(v["ground_height_m"].get<double>(), ground_truth, std::max(1.0, relief));
  // Horizontal positions do not depend on the vertical reference.
  const std::vector<double> err =
      HorizontalErrors(ws / "outputs" / "cameras.csv", Survey() / "truth.json");
  ASSERT_FALSE(err.empty());
  EXPECT_LE(err[err.size() / 2], 2.0);
  // A raster that is no DEM (three bands) is bad input naming it, and leaves no georeference.
  const Result wrong =
      RunCli(RunArgs(Survey() / "images", ws) + " --dem " + Q(Survey() / "satellite.tif"));
  EXPECT_EQ(wrong.code, 3) << wrong.out;
  EXPECT_NE(wrong.out.find("satellite.tif"), std::string::npos) << wrong.out;
  EXPECT_FALSE(fs::exists(ws / "georef.json"));
  const Result both = RunCli(RunArgs(Survey() / "images", ws) + " --dem " +
                             Q(Survey() / "dem.tif") + " --ground-height 10");
  EXPECT_EQ(both.code, 2) << both.out;
}

// A disk that fills in the middle of a stage: exit 3 naming the file, no
// temporary or half-written file left, the finished stages' outputs intact,
// no report of an earlier run passed off as this one's; once there is room,
// a rerun finishes the job from the failed stage on.
TEST_F(Pipeline, FullDiskFailsCleanlyAndARerunFinishes) {
  ASSERT_EQ(run_.code, 0) << run_.out;
  if (geteuid() != 0) GTEST_SKIP() << "needs root to mount a small tmpfs as the full disk";
  const fs::path mnt = Root() / "full_disk";
  fs::create_directories(mnt);
  std::system(("umount " + Q(mnt) + " 2>/dev/null").c_str());
  if (std::system(("mount -t tmpfs -o size=24m tmpfs " + Q(mnt)).c_str()) != 0) {
    GTEST_SKIP() << "cannot mount a tmpfs here";
  }
  struct Unmount {
    fs::path dir;
    ~Unmount() { std::system(("umount '" + dir.string() + "'").c_str()); }
  } unmount{mnt};
  const fs::path ws = mnt / "ws";
  fs::copy(Ws(), ws, fs::copy_options::recursive);
  // Fill the disk, then leave 1 MB: the render at twice the size needs more
  // than the outputs it replaces free.
  const fs::path filler = mnt / "filler";
  {
    std::ofstream f(filler, std::ios::binary);
    const std::string block(1 << 16, 'x');
    while (f.write(block.data(), block.size())) {
    }
  }
  fs::resize_file(filler, fs::file_size(filler) - (1 << 20));

  const Result full = RunCli(RunArgs(Survey() / "images", ws) + " --render-size 3200");
  EXPECT_EQ(full.code, 3) << full.out;
  EXPECT_NE(full.out.find("error: "), std::string::npos) << full.out;
  EXPECT_NE(full.out.find(ws.string()), std::string::npos)
      << "the message names no file: " << full.out;
  EXPECT_NE(full.out.find("No space left on device"), std::string::npos) << full.out;
  for (const auto& e : fs::recursive_directory_iterator(ws)) {
    EXPECT_EQ(e.path().filename().string().find(".tmp-"), std::string::npos)
        << "left behind: " << e.path();
  }
  // The reconstruction survived; nothing downstream of the failed stage is left.
  EXPECT_TRUE(fs::exists(ws / "level.json"));
  EXPECT_TRUE(fs::exists(ws / "model_leveled" / "points3D.bin"));
  EXPECT_FALSE(fs::exists(ws / "georef.json"));
  EXPECT_FALSE(fs::exists(ws / "outputs" / "cameras.csv"));
  if (fs::exists(ws / "outputs" / "report.json")) {
    EXPECT_EQ(ReadJsonFile(ws / "outputs" / "report.json")["status"], "failed");
  }

  fs::remove(filler);
  const Result rerun = RunCli(RunArgs(Survey() / "images", ws) + " --render-size 3200");
  ASSERT_EQ(rerun.code, 0) << rerun.out;
  const Json report = ReadJsonFile(ws / "outputs" / "report.json");
  EXPECT_EQ(report["stages"][0]["status"], "skipped (up to date)");
  EXPECT_EQ(report["stages"][1]["status"], "done");
  EXPECT_TRUE(fs::exists(ws / "outputs" / "cameras.csv"));
}

// The render follows the satellite's resolution: a render coarser than
// the satellite (240 px for a flight the 1600 px default renders at ~0.2
// satellite px per pixel) is rendered again at the aim, before registering
// when the GPS prior predicts the scale, after the first answer without it;
// the cameras are no worse than with the coarse render kept.
TEST_F(Pipeline, CoarseRenderIsRenderedAgainAtTheSatellitesResolution) {
  ASSERT_EQ(run_.code, 0) << run_.out;
  auto run = [&](const std::string& name, const std::string& flags, Json* reg) {
    const fs::path ws = Root() / name;
    fs::remove_all(ws);
    fs::copy(Ws(), ws, fs::copy_options::recursive);
    const Result r = RunCli(RunArgs(Survey() / "images", ws) + " --render-size 240 " + flags);
    EXPECT_EQ(r.code, 0) << name << ": " << r.out;
    *reg = ReadJsonFile(ws / "register.json");
    return HorizontalErrors(ws / "outputs" / "cameras.csv", Survey() / "truth.json");
  };
  Json kept, predicted, answered;
  const std::vector<double> coarse = run("ws_coarse", "--render-follow-scale 0", &kept);
  const std::vector<double> gps = run("ws_follow_gps", "", &predicted);
  // Without the GPS prior, the user's position hint keeps the coarse render's
  // search to the flight's neighbourhood (it gives no scale: the answer's
  // scale is what makes the render follow).
  const Json truth = ReadJsonFile(Survey() / "truth.json");
  const std::string where = " --prior-lat " + std::to_string(truth["origin"]["lat"].get<double>()) +
                            " --prior-lon " + std::to_string(truth["origin"]["lon"].get<double>()) +
                            " --prior-radius-m 150";
  const std::vector<double> nogps = run("ws_follow_nogps", "--no-gps-prior" + where, &answered);
  ASSERT_FALSE(kept["hints"].contains("resolution")) << kept["hints"].dump();
  // With the GPS prior: rendered at the aim before the registration.
  const Json& p = predicted["hints"]["resolution"];
  EXPECT_GT(p["predicted_scale"].get<double>(), 1.0) << p.dump();
  EXPECT_NEAR(predicted["scale"].get<double>(), 0.35, 0.35 * 0.2) << predicted.dump();
  // Without it: the first answer's scale says so; the second registration,
  // around the first answer, confirms it and is adopted.
  const Json& a = answered["hints"]["resolution"];
  EXPECT_GT(a["first_scale"].get<double>(), 1.0) << a.dump();
  EXPECT_TRUE(a["adopted"].get<bool>()) << a.dump();
  EXPECT_NEAR(answered["scale"].get<double>(), 0.35, 0.35 * 0.05) << answered.dump();
  EXPECT_EQ(ReadNadirViewJson((Root() / "ws_follow_nogps" / "nadir.json").string()).width,
            a["rendered"]["width"].get<int>());
  ASSERT_FALSE(coarse.empty());
  for (const auto* e : {&gps, &nogps}) {
    ASSERT_EQ(e->size(), coarse.size());
    std::printf("render follow: median camera error %.2f m (coarse render kept: %.2f m)\n",
                (*e)[e->size() / 2], coarse[coarse.size() / 2]);
    EXPECT_LE((*e)[e->size() / 2], coarse[coarse.size() / 2] + 0.1);
    EXPECT_LE((*e)[e->size() / 2], 2.0);
  }
}

// A satellite of another place: tests/pipeline/reliability_test.cc
// (ASatelliteOfElsewhereIsBadInputBeforeAnyStage, exit 3 before any stage).

}  // namespace
}  // namespace geoalign
