// Batch semantics with a stand-in for `geoalign run`: flights are found,
// every flight runs even when one fails, the summary says why, the exit code
// is the most serious. (The real pipeline end to end is in pipeline_test.cc.)
#include "pipeline/batch.h"

#include <sys/stat.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <thread>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "georef/export.h"
#include "georef/raster.h"

namespace geoalign {
namespace {

namespace fs = std::filesystem;

class Batch : public ::testing::Test {
 protected:
  void SetUp() override {
    // One folder per test: ctest runs test cases in parallel processes.
    root_ = fs::path(GEOALIGN_TEST_TMP_DIR) / "batch" /
            ::testing::UnitTest::GetInstance()->current_test_info()->name();
    fs::remove_all(root_);
    survey_ = root_ / "survey";
    for (const char* f : {"a_good", "b_corrupt", "c_rejected", "d good with spaces"}) {
      fs::create_directories(survey_ / f);
      std::ofstream(survey_ / f / "IMG_0001.JPG") << "x";
    }
    std::ofstream(survey_ / "b_corrupt" / "corrupt") << "";
    std::ofstream(survey_ / "c_rejected" / "reject") << "";
    fs::create_directories(survey_ / "empty_folder");
    fs::create_directories(survey_ / "nested" / "images");
    std::ofstream(survey_ / "nested" / "images" / "p.jpg") << "x";
    std::ofstream(root_ / "sat.tif") << "x";
    // Stand-in for `geoalign run --images I --satellite S --out W --json-progress`.
    fake_ = root_ / "fake-geoalign";
    std::ofstream(fake_) << R"(#!/bin/sh
images="$3"; out="$7"
echo '{"stage":"reconstruct","done":1,"total":1,"message":""}' >&2
if [ -e "$images/corrupt" ]; then echo "error: $images/IMG_0001.JPG: corrupt JPEG" >&2; exit 3; fi
if [ -e "$images/reject" ]; then echo "error: registration rejected: confidence 0.12 under the gate 0.5" >&2; exit 4; fi
mkdir -p "$out/outputs"
echo "${10}" > "$out/threads"; echo x >> "$out/runs"
echo '{"status":"ok","summary":{"photos_georeferenced":12}}' > "$out/outputs/report.json"
exit 0
)";
    ::chmod(fake_.c_str(), 0755);
  }
  fs::path root_, survey_, fake_;
};

TEST_F(Batch, FindsFlightFoldersWithPhotos) {
  const auto flights = FindFlights(survey_);
  ASSERT_EQ(flights.size(), 5u);
  EXPECT_EQ(flights[0].name, "a_good");
  EXPECT_EQ(flights[3].name, "d good with spaces");
  EXPECT_EQ(flights[4].name, "nested");
  EXPECT_EQ(flights[4].images_dir, survey_ / "nested" / "images");
}

TEST_F(Batch, OneFailureDoesNotStopTheOthers) {
  BatchOptions o;
  o.satellite = (root_ / "sat.tif").string();
  o.executable = fake_.string();
  o.jobs = 2;
  const BatchReport r = RunBatch(o, survey_, root_ / "out", nullptr);
  ASSERT_EQ(r.flights.size(), 5u);
  EXPECT_EQ(r.flights[0].status, "ok");
  EXPECT_EQ(r.flights[0].figures["photos_georeferenced"], 12);
  EXPECT_EQ(r.flights[1].status, "failed");
  EXPECT_EQ(r.flights[1].exit_code, 3);
  EXPECT_NE(r.flights[1].reason.find("corrupt JPEG"), std::string::npos) << r.flights[1].reason;
  EXPECT_EQ(r.flights[2].status, "rejected");
  EXPECT_EQ(r.flights[2].exit_code, 4);
  EXPECT_EQ(r.flights[3].status, "ok");
  EXPECT_EQ(r.flights[4].status, "ok");
  EXPECT_EQ(r.exit_code, ExitCode::kBadInput);  // bad input outranks a rejection

  const Json s = ReadJsonFile(root_ / "out" / "summary.json");
  ASSERT_EQ(s["flights"].size(), 5u);
  for (const auto& f : s["flights"]) {
    for (const char* k : {"name", "status", "exit_code", "reason", "workspace"}) {
      EXPECT_TRUE(f.contains(k)) << k;
    }
  }
  EXPECT_EQ(s["flights"][2]["reason"], "registration rejected: confidence 0.12 under the gate 0.5");
  EXPECT_TRUE(fs::exists(root_ / "out" / "summary.html"));
  EXPECT_TRUE(fs::exists(root_ / "out" / "a_good" / "run.log"));
}

TEST_F(Batch, LinkLoopsAndAFlightNamedLikeAnOutputAreFailedWithTheirReasonTheRestRuns) {
  // A symbolic-link loop beside the flights and inside one, a dangling link,
  // and a flight folder named like the batch's summary (issue 17).
  fs::create_symlink("loop", survey_ / "loop");
  fs::create_symlink("loopy", survey_ / "a_good" / "loopy");
  fs::create_symlink("nowhere", survey_ / "dangling");
  fs::create_directories(survey_ / "summary.json");
  std::ofstream(survey_ / "summary.json" / "p.jpg") << "x";
  BatchOptions o;
  o.satellite = (root_ / "sat.tif").string();
  o.executable = fake_.string();
  const BatchReport r = RunBatch(o, survey_, root_ / "out", nullptr);
  std::map<std::string, FlightResult> by_name;
  for (const FlightResult& f : r.flights) by_name[f.flight.name] = f;
  ASSERT_EQ(r.flights.size(), 7u);
  EXPECT_EQ(by_name.count("dangling"), 0u) << "a dangling link is not a flight";
  EXPECT_EQ(by_name["a_good"].status, "ok") << by_name["a_good"].reason;
  EXPECT_EQ(by_name["nested"].status, "ok");
  EXPECT_EQ(by_name["loop"].status, "failed");
  EXPECT_EQ(by_name["loop"].exit_code, 3);
  EXPECT_NE(by_name["loop"].reason.find("symbolic links"), std::string::npos)
      << by_name["loop"].reason;
  EXPECT_EQ(by_name["summary.json"].status, "failed");
  EXPECT_NE(by_name["summary.json"].reason.find("the batch's own outputs"), std::string::npos);
  EXPECT_TRUE(fs::is_regular_file(root_ / "out" / "summary.json"));
  const Json s = ReadJsonFile(root_ / "out" / "summary.json");
  ASSERT_EQ(s["flights"].size(), 7u);
  for (const auto& f : s["flights"]) EXPECT_NE(f["status"], "pending") << f.dump();
  EXPECT_EQ(r.exit_code, ExitCode::kBadInput);
}

int ReadInt(const fs::path& p) {
  int v = -1;
  std::ifstream(p) >> v;
  return v;
}
int CountLines(const fs::path& p) {
  std::ifstream in(p);
  int n = 0;
  for (std::string line; std::getline(in, line);) ++n;
  return n;
}

TEST(BatchThreads, SplitBetweenTheFlightsAtOnce) {
  EXPECT_EQ(ThreadsPerFlight(4, 1), 4);
  EXPECT_EQ(ThreadsPerFlight(4, 2), 2);
  EXPECT_EQ(ThreadsPerFlight(5, 2), 2);
  EXPECT_EQ(ThreadsPerFlight(2, 4), 1);  // never below one
  const int cores = static_cast<int>(std::thread::hardware_concurrency());
  EXPECT_EQ(ThreadsPerFlight(0, 1), std::max(1, cores));
  EXPECT_EQ(ThreadsPerFlight(0, 64), 1);
}

TEST_F(Batch, JobsSplitTheThreadsAndARerunSkipsDoneFlights) {
  BatchOptions o;
  o.satellite = (root_ / "sat.tif").string();
  o.executable = fake_.string();
  o.jobs = 2;
  o.threads = 6;
  const fs::path out = root_ / "out5";
  const BatchReport first = RunBatch(o, survey_, out, nullptr);
  EXPECT_EQ(first.engine, "local");
  EXPECT_EQ(ReadInt(out / "a_good" / "threads"), 3);  // 6 cores, 2 flights at once
  EXPECT_EQ(ReadInt(out / "nested" / "threads"), 3);
  // The rerun runs only the failed flight; the ok and rejected ones keep
  // their results, marked skipped.
  const BatchReport second = RunBatch(o, survey_, out, nullptr);
  ASSERT_EQ(second.flights.size(), 5u);
  EXPECT_EQ(CountLines(out / "a_good" / "runs"), 1);
  EXPECT_TRUE(second.flights[0].skipped);
  EXPECT_EQ(second.flights[0].status, "ok");
  EXPECT_FALSE(second.flights[1].skipped);  // b_corrupt failed: runs again
  EXPECT_EQ(second.flights[1].status, "failed");
  EXPECT_TRUE(second.flights[2].skipped);  // rejected is done too
  EXPECT_EQ(second.flights[2].status, "rejected");
  EXPECT_EQ(second.exit_code, first.exit_code);
  const Json s = ReadJsonFile(out / "summary.json");
  EXPECT_EQ(s["engine"], "local");
  EXPECT_EQ(s["flights"][0]["skipped"], true);
  // --force runs every flight again, on one job with all six threads.
  o.force = true;
  o.jobs = 1;
  RunBatch(o, survey_, out, nullptr);
  EXPECT_EQ(CountLines(out / "a_good" / "runs"), 2);
  EXPECT_EQ(ReadInt(out / "a_good" / "threads"), 6);
}

TEST_F(Batch, AllOkIsExitZeroAndRejectionIsFour) {
  fs::remove_all(survey_ / "b_corrupt");
  BatchOptions o;
  o.satellite = (root_ / "sat.tif").string();
  o.executable = fake_.string();
  EXPECT_EQ(RunBatch(o, survey_, root_ / "out2", nullptr).exit_code, ExitCode::kNoAnswer);
  fs::remove_all(survey_ / "c_rejected");
  EXPECT_EQ(RunBatch(o, survey_, root_ / "out3", nullptr).exit_code, ExitCode::kOk);
}

TEST_F(Batch, SurveyWithoutPhotosIsBadInput) {
  BatchOptions o;
  o.satellite = (root_ / "sat.tif").string();
  o.executable = fake_.string();
  try {
    RunBatch(o, survey_ / "empty_folder", root_ / "out4", nullptr);
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kBadInput);
  }
}

// summary.html's map: the overview is the raster downsampled and made once
// (again when the raster changes), an ok flight's footprint.geojson comes
// back in the raster's pixels, a failed flight has none, and a raster that
// cannot be read is said instead of the map.
TEST_F(Batch, SummaryMapOverviewOnceAndFootprintsInRasterPixels) {
  const fs::path out = root_ / "map";
  fs::create_directories(out);
  const std::string sat = (root_ / "real.tif").string();
  const GeoTransform gt = {500000, 0.5, 0, 4300000, 0, -0.5};
  WriteGeoTiff(sat, ImageU8(400, 200, 3, 90), gt, "EPSG:32613");
  BatchReport r;
  r.satellite = sat;
  r.flights.resize(2);
  r.flights[0].flight.name = "a";
  r.flights[0].status = "ok";
  r.flights[0].workspace = root_ / "ws_a";
  r.flights[1].flight.name = "b";
  r.flights[1].workspace = root_ / "ws_b";  // failed: not drawn even with a footprint
  const auto raster = GeoRaster::Open(sat);
  const std::vector<Eigen::Vector2d> corners = {{100, 50}, {220, 40}, {210, 150}, {90, 140}};
  std::vector<LatLon> ring;  // pixel corners -> the centre convention of Wgs84FromPixel
  for (const auto& c : corners)
    ring.push_back(raster->Wgs84FromPixel(c - Eigen::Vector2d(0.5, 0.5)));
  for (const char* ws : {"ws_a", "ws_b"}) {
    fs::create_directories(root_ / ws / "outputs");
    WriteFootprintGeoJson((root_ / ws / "outputs" / "footprint.geojson").string(), ring);
  }

  const BatchSummaryMap map = MakeBatchSummaryMap(out, r, 100);
  ASSERT_TRUE(map.error.empty()) << map.error;
  EXPECT_EQ(map.image, "summary-satellite.jpg");
  EXPECT_EQ(map.width, 100);
  EXPECT_EQ(map.height, 50);
  EXPECT_DOUBLE_EQ(map.scale, 0.25);
  EXPECT_EQ(cv::imread((out / map.image).string()).size(), cv::Size(100, 50));
  ASSERT_EQ(map.footprints.size(), 2u);
  ASSERT_EQ(map.footprints[0].size(), corners.size());
  for (size_t i = 0; i < corners.size(); ++i) {
    EXPECT_LT((map.footprints[0][i] - corners[i]).norm(), 0.01) << i;
  }
  EXPECT_TRUE(map.footprints[1].empty());
  const std::string html = BatchSummaryHtml(r, map);
  EXPECT_NE(html.find("data-flight=\"a\""), std::string::npos);
  EXPECT_EQ(html.find("data-flight=\"b\""), std::string::npos);
  EXPECT_NE(html.find("<li>b: <span class=\"failed\">"), std::string::npos);

  // Made once: a second summary keeps the file; a changed raster remakes it.
  const auto written = fs::last_write_time(out / map.image);
  EXPECT_EQ(MakeBatchSummaryMap(out, r, 100).height, 50);
  EXPECT_EQ(fs::last_write_time(out / map.image), written);
  WriteGeoTiff(sat, ImageU8(400, 300, 3, 90), gt, "EPSG:32613");
  EXPECT_EQ(MakeBatchSummaryMap(out, r, 100).height, 75);
  EXPECT_EQ(cv::imread((out / map.image).string()).rows, 75);

  r.satellite = (root_ / "sat.tif").string();  // "x": not a raster
  const BatchSummaryMap none = MakeBatchSummaryMap(out, r);
  EXPECT_TRUE(none.image.empty());
  EXPECT_NE(none.error.find("sat.tif"), std::string::npos) << none.error;
  EXPECT_NE(BatchSummaryHtml(r, none).find("No map of the footprints: "), std::string::npos);
}

}  // namespace
}  // namespace geoalign
