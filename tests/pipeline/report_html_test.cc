// report.html and summary.html as a person sees them: loaded in a real
// headless Chromium, every picture decoded, the numbers on the page.
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "pipeline/batch.h"
#include "pipeline/report.h"
#include "tests/pipeline/chromium.h"

namespace geoalign {
namespace {

namespace fs = std::filesystem;

cv::Mat Pattern(int w, int h, int seed) {
  cv::Mat img(h, w, CV_8UC3);
  cv::randu(img, cv::Scalar::all(0), cv::Scalar::all(255));
  cv::circle(img, {w / 2, h / 2}, std::min(w, h) / 4, cv::Scalar(seed, 200, 30), cv::FILLED);
  return img;
}

class ReportHtml : public ::testing::Test {
 protected:
  void SetUp() override {
    if (ChromiumPath().empty())
      GTEST_SKIP() << "chromium is not installed (scripts/install-deps.sh installs it)";
    dir_ = fs::path(GEOALIGN_TEST_TMP_DIR) / "report_html" /
           ::testing::UnitTest::GetInstance()->current_test_info()->name();
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  fs::path dir_;
};

TEST_F(ReportHtml, RunReportShowsEveryPictureAndTheNumbers) {
  RunReport r;
  r.status = "ok";
  r.summary["photos"] = 30;
  r.summary["confidence"] = 0.8734;
  r.summary["center_lat"] = 46.842;
  r.registration = {
      {"status", "ok"},
      {"num_inliers", 412},
      {"residual_px", 0.71},
      {"hypotheses",
       {{{"rotation_deg", 0}, {"num_inliers", 412}}, {{"rotation_deg", 90}, {"num_inliers", 9}}}}};
  r.stages = {{{"stage", "reconstruct"}, {"status", "done"}, {"time_s", 61.5}}};
  r.warnings = {"vertical reference: none given, heights relative to the ground"};
  r.figures.push_back({"overlay", "render over the satellite image", Pattern(320, 200, 10)});
  r.figures.push_back(
      {"map", "footprint and cameras",
       DrawMapFigure(Pattern(300, 300, 90), {100, 100},
                     {{110, 110}, {300, 110}, {300, 300}, {110, 300}}, {{200, 200}})});
  WriteRunReport(dir_, r);
  ASSERT_TRUE(fs::exists(dir_ / "overlay.jpg"));
  ASSERT_TRUE(fs::exists(dir_ / "map.jpg"));

  const std::string dom = DumpDom(dir_ / "report.html");
  ASSERT_FALSE(dom.empty()) << "chromium printed no DOM";
  EXPECT_NE(dom.find("data-images-loaded=\"2\""), std::string::npos) << "not every picture decoded";
  EXPECT_NE(dom.find("0.8734"), std::string::npos);
  EXPECT_NE(dom.find(">412<"), std::string::npos);
  EXPECT_NE(dom.find("vertical reference"), std::string::npos);
  EXPECT_NE(dom.find("id=\"status\" class=\"ok\""), std::string::npos);
}

TEST_F(ReportHtml, BatchSummaryListsFlightsWithThumbnails) {
  BatchReport b;
  FlightResult ok;
  ok.flight.name = "flight_a";
  ok.workspace = dir_ / "flight_a";
  ok.status = "ok";
  ok.exit_code = 0;
  ok.figures = {{"photos_georeferenced", 28}};
  fs::create_directories(ok.workspace / "outputs");
  cv::imwrite((ok.workspace / "outputs" / "overlay.jpg").string(), Pattern(200, 120, 50));
  FlightResult bad;
  bad.flight.name = "flight_b";
  bad.workspace = dir_ / "flight_b";
  bad.status = "failed";
  bad.exit_code = 3;
  bad.reason = "images/x.jpg: corrupt JPEG";
  b.flights = {ok, bad};
  std::ofstream(dir_ / "summary.html") << BatchSummaryHtml(b);
  const std::string dom = DumpDom(dir_ / "summary.html");
  EXPECT_NE(dom.find("data-images-loaded=\"1\""), std::string::npos);
  EXPECT_NE(dom.find("flight_b"), std::string::npos);
  EXPECT_NE(dom.find("corrupt JPEG"), std::string::npos);
  EXPECT_NE(dom.find("photos_georeferenced: 28"), std::string::npos);
}

}  // namespace
}  // namespace geoalign
