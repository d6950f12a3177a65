// locate/ on a generated survey with known truth (`geoalign synth --preset
// test`, 5 photos): the nadir photos fixed within metres of their true
// centres with their own GPS prior and, GNSS-denied, from an area prior and
// the sequence; a photo of elsewhere rejected; a corrupt photo `failed` while
// the others are done; the CLI's files and exit codes.
#include "locate/locate.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "core/gimbal.h"
#include "core/json_io.h"
#include "georef/geodesy.h"
#include "locate/anchors.h"
#include "locate/capture_info.h"
#include "locate/locate_io.h"
#include "locate/stabilised_view.h"
#include "locate/track_smoothing.h"
#include "tests/cli_runner.h"

namespace geoalign {
namespace {

namespace fs = std::filesystem;

std::string Q(const fs::path& p) { return "'" + p.string() + "'"; }

std::vector<std::string> ReadLines(const fs::path& path) {
  std::ifstream in(path);
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

class Locate : public ::testing::Test {
 protected:
  static fs::path Root() { return fs::path(GEOALIGN_TEST_TMP_DIR) / "locate"; }
  static fs::path Survey() { return Root() / "survey"; }

  static void SetUpTestSuite() {
    fs::remove_all(Root());
    fs::create_directories(Root());
    synth_ = RunCli("synth --preset test --num-images 5 --quiet --out " + Q(Survey()));
  }

  void SetUp() override {
    ASSERT_EQ(synth_.code, 0) << synth_.out;
    truth_ = ReadJsonFile(Survey() / "truth.json");
    satellite_ = GeoRaster::Open((Survey() / "satellite.tif").string());
    dem_ = DemRaster::Open((Survey() / "dem.tif").string(), DemOptions{"ellipsoid"});
  }

  // Horizontal distance (m) of a fix from the photo's true centre.
  double ErrorM(const LocatedPhoto& p) const {
    for (const Json& t : truth_["images"]) {
      if (t["name"] != p.name) continue;
      const LocalEnu enu(t["lat"].get<double>(), t["lon"].get<double>(), 0.0);
      return enu.EnuFromWgs84(p.lat, p.lon, 0.0).head<2>().norm();
    }
    ADD_FAILURE() << "no truth for " << p.name;
    return 1e9;
  }
  const Json& TruthOf(const std::string& name) const {
    for (const Json& t : truth_["images"])
      if (t["name"] == name) return t;
    throw std::runtime_error("no truth for " + name);
  }

  static CliResult synth_;
  Json truth_;
  std::unique_ptr<GeoRaster> satellite_;
  std::unique_ptr<DemRaster> dem_;
};
CliResult Locate::synth_;

TEST_F(Locate, NadirPhotosWithTheirGpsAreFixedWithinMetresOfTruth) {
  const LocateReport report =
      LocatePhotos(ListPhotos(Survey() / "images"), *satellite_, dem_.get(), LocateOptions{});
  ASSERT_EQ(report.photos.size(), 5u);
  EXPECT_EQ(report.num_ok, 5);
  std::vector<double> errors;
  for (const LocatedPhoto& p : report.photos) {
    ASSERT_TRUE(p.ok()) << p.name << ": " << p.reason;
    EXPECT_EQ(p.prior_source, "gps");
    EXPECT_EQ(p.attitude_source, "assumed nadir");  // the synthetic photos carry no XMP
    EXPECT_EQ(p.height_source, "gps - dem");
    const Json& t = TruthOf(p.name);
    const double error = ErrorM(p);
    errors.push_back(error);
    // The GPS noise is 2 m per axis and the attitude (about 1.5 degrees at
    // 80 m) is unknown: a fix within 5 m, and its height within 3 m.
    EXPECT_LT(error, 5.0) << p.name;
    ASSERT_TRUE(p.alt_m.has_value());
    EXPECT_NEAR(*p.alt_m, t["height_m"].get<double>(), 3.0) << p.name;
    EXPECT_LT(std::abs(WrapDegrees180(p.yaw_deg - t["yaw_deg"].get<double>())), 2.0) << p.name;
    EXPECT_GT(p.sigma_m, 0.5);
    EXPECT_LT(p.sigma_m, 5.0);
    ASSERT_TRUE(p.prior_shift_m.has_value());
    EXPECT_LT(*p.prior_shift_m, 15.0);
  }
  std::sort(errors.begin(), errors.end());
  EXPECT_LT(errors[errors.size() / 2], 3.0);
}

TEST_F(Locate, GnssDeniedPhotosAreFixedFromAnAreaPriorAndTheSequence) {
  LocateOptions options;
  options.use_gps_prior = false;
  options.prior_lat = truth_["origin"]["lat"].get<double>();
  options.prior_lon = truth_["origin"]["lon"].get<double>();
  options.prior_radius_m = 150;
  const LocateReport report =
      LocatePhotos(ListPhotos(Survey() / "images"), *satellite_, dem_.get(), options);
  ASSERT_EQ(report.photos.size(), 5u);
  EXPECT_EQ(report.photos[0].prior_source, "area");
  EXPECT_GE(report.num_ok, 4);
  int from_sequence = 0;
  for (const LocatedPhoto& p : report.photos) {
    from_sequence += p.prior_source == "sequence";
    if (p.ok()) {
      EXPECT_LT(ErrorM(p), 5.0) << p.name;
    }
  }
  EXPECT_GE(from_sequence, 3);  // after the first fix, the previous fix is the prior
}

// Anchors (photos fixed by other means) before and after a photo in capture
// order: the prior is interpolated at its capture time, the window grows
// with the time to the nearer one, the heading is used where both agree.
TEST_F(Locate, AnchorsAroundAPhotoGiveItsPriorAndTheyLocateItWithoutGps) {
  auto anchor = [&](const std::string& name, double yaw) {
    const Json& t = TruthOf(name);
    return AnchorFix{Survey() / "images" / name,
                     {t["lat"].get<double>(), t["lon"].get<double>()},
                     t["height_m"].get<double>(),
                     yaw};
  };
  const Json& t1 = TruthOf("img_0001.jpg");
  const Json& t3 = TruthOf("img_0003.jpg");
  const AnchorTimeline timeline({anchor("img_0003.jpg", 10.0), anchor("img_0001.jpg", 20.0)});
  LocateOptions options;
  const CaptureInfo c2 = ReadCaptureInfo(Survey() / "images" / "img_0002.jpg");
  ASSERT_TRUE(c2.time_s.has_value());
  const std::optional<AnchorPrior> mid = timeline.PriorAt({c2.time_s, "img_0002.jpg"}, options);
  ASSERT_TRUE(mid.has_value());
  // The synthetic photos are 2 s apart: halfway, 2 s to either anchor.
  EXPECT_NEAR(mid->position.lat, 0.5 * (t1["lat"].get<double>() + t3["lat"].get<double>()), 1e-9);
  EXPECT_NEAR(mid->position.lon, 0.5 * (t1["lon"].get<double>() + t3["lon"].get<double>()), 1e-9);
  EXPECT_NEAR(mid->dt_s, 2.0, 1e-9);
  EXPECT_NEAR(mid->radius_m, options.anchor_radius_m + 2.0 * options.anchor_growth_m_per_s, 1e-9);
  ASSERT_TRUE(mid->yaw_deg.has_value());
  EXPECT_NEAR(*mid->yaw_deg, 15.0, 1e-9);
  EXPECT_NEAR(mid->yaw_spread_deg, 10.0, 1e-9);
  // After the last anchor: its position, the window growing with the time since.
  const CaptureInfo c5 = ReadCaptureInfo(Survey() / "images" / "img_0005.jpg");
  const std::optional<AnchorPrior> after = timeline.PriorAt({c5.time_s, "img_0005.jpg"}, options);
  ASSERT_TRUE(after.has_value());
  EXPECT_NEAR(after->dt_s, 4.0, 1e-9);
  EXPECT_NEAR(after->position.lat, t3["lat"].get<double>(), 1e-12);
  EXPECT_FALSE(after->yaw_deg.has_value());
  options.max_sequence_radius_m = 20;  // wider than this: no anchor prior
  EXPECT_FALSE(timeline.PriorAt({c5.time_s, "img_0005.jpg"}, options).has_value());

  // Located with the anchors and no GPS: the anchors are the prior, and the
  // fixes land within metres of the truth.
  LocateOptions located;
  located.use_gps_prior = false;
  const std::vector<fs::path> photos = {Survey() / "images" / "img_0002.jpg",
                                        Survey() / "images" / "img_0004.jpg"};
  const std::vector<AnchorFix> anchors = {
      anchor("img_0001.jpg", TruthOf("img_0001.jpg")["yaw_deg"].get<double>()),
      anchor("img_0003.jpg", TruthOf("img_0003.jpg")["yaw_deg"].get<double>()),
      anchor("img_0005.jpg", TruthOf("img_0005.jpg")["yaw_deg"].get<double>())};
  const LocateReport report = LocatePhotos(photos, *satellite_, dem_.get(), located, {}, anchors);
  ASSERT_EQ(report.photos.size(), 2u);
  for (const LocatedPhoto& p : report.photos) {
    ASSERT_TRUE(p.ok()) << p.name << ": " << p.reason;
    EXPECT_EQ(p.prior_source, "anchors");
    EXPECT_EQ(p.height_source, "anchors");
    EXPECT_LT(ErrorM(p), 5.0) << p.name;
  }
}

TEST_F(Locate, APhotoOfSomewhereElseIsRejected) {
  // The survey photo mirrored (no EXIF): a scene that the raster does not
  // hold anywhere, searched inside the area prior.
  const fs::path dir = Root() / "elsewhere";
  fs::remove_all(dir);
  fs::create_directories(dir);
  cv::Mat photo = cv::imread((Survey() / "images" / "img_0003.jpg").string());
  ASSERT_FALSE(photo.empty());
  cv::Mat mirrored;
  cv::flip(photo, mirrored, 1);
  cv::imwrite((dir / "mirrored.png").string(), mirrored);
  LocateOptions options;
  options.prior_lat = truth_["origin"]["lat"].get<double>();
  options.prior_lon = truth_["origin"]["lon"].get<double>();
  options.prior_radius_m = 60;
  options.altitude_m = 80;
  const LocateReport report = LocatePhotos(ListPhotos(dir), *satellite_, dem_.get(), options);
  ASSERT_EQ(report.photos.size(), 1u);
  EXPECT_EQ(report.photos[0].status, "rejected") << ErrorM(report.photos[0]);
  EXPECT_EQ(report.photos[0].prior_source, "area");
  EXPECT_EQ(report.photos[0].camera_source, "assumed (no focal length in EXIF)");
  EXPECT_NE(report.photos[0].reason.find("registration"), std::string::npos);
  EXPECT_EQ(report.num_ok, 0);
}

TEST_F(Locate, ACorruptPhotoFailsAndTheOthersAreDone) {
  const fs::path dir = Root() / "corrupt";
  fs::remove_all(dir);
  fs::create_directories(dir / "images");
  for (const char* name : {"img_0001.jpg", "img_0002.jpg"})
    fs::copy_file(Survey() / "images" / name, dir / "images" / name);
  std::ofstream(dir / "images" / "broken.jpg") << "\xff\xd8 not a jpeg at all";
  const CliResult r = RunCli("locate --quiet --images " + Q(dir / "images") + " --satellite " +
                             Q(Survey() / "satellite.tif") + " --dem " + Q(Survey() / "dem.tif") +
                             " --dem-vertical ellipsoid --out " + Q(dir / "out"));
  ASSERT_EQ(r.code, 0) << r.out;
  const std::vector<std::string> csv = ReadLines(dir / "out" / "locations.csv");
  ASSERT_EQ(csv.size(), 4u);
  EXPECT_EQ(csv[0], kLocationsCsvHeader);
  EXPECT_EQ(csv[0],
            "image,status,lat,lon,alt_m,yaw_deg,pitch_deg,roll_deg,sigma_m,confidence,"
            "prior_shift_m");
  std::map<std::string, std::string> rows;
  for (size_t i = 1; i < csv.size(); ++i) rows[csv[i].substr(0, csv[i].find(','))] = csv[i];
  // Capture order: the two photos with a time first, the broken one last.
  EXPECT_EQ(csv[1].substr(0, 12), "img_0001.jpg");
  EXPECT_EQ(csv[3], "broken.jpg,failed,,,,,,,,,");
  EXPECT_EQ(rows["img_0002.jpg"].substr(0, 16), "img_0002.jpg,ok,");
  const Json json = ReadJsonFile(dir / "out" / "locate.json");
  EXPECT_EQ(json["summary"]["num_ok"], 2);
  EXPECT_EQ(json["summary"]["num_failed"], 1);
  EXPECT_NE(json["photos"][2]["reason"].get<std::string>().find("broken.jpg"), std::string::npos);
  EXPECT_EQ(json["photos"][0]["registration"]["status"], "ok");
  const Json geo = ReadJsonFile(dir / "out" / "locations.geojson");
  ASSERT_EQ(geo["features"].size(), 3u);
  EXPECT_EQ(geo["features"][0]["geometry"]["type"], "Point");
  EXPECT_TRUE(geo["features"][2]["geometry"].is_null());
  std::ifstream html(dir / "out" / "report.html");
  const std::string page((std::istreambuf_iterator<char>(html)), std::istreambuf_iterator<char>());
  EXPECT_NE(page.find("id=\"track\""), std::string::npos);
  EXPECT_NE(page.find("alt=\"overlay\""), std::string::npos);

  // Nothing localised: exit 4, the files still written.
  fs::remove(dir / "images" / "img_0001.jpg");
  fs::remove(dir / "images" / "img_0002.jpg");
  const CliResult none = RunCli("locate --quiet --images " + Q(dir / "images") + " --satellite " +
                                Q(Survey() / "satellite.tif") + " --out " + Q(dir / "out2"));
  EXPECT_EQ(none.code, 4) << none.out;
  EXPECT_TRUE(fs::exists(dir / "out2" / "locations.csv"));
}

TEST_F(Locate, BadInputsAndUsageErrorsHaveTheirExitCodes) {
  const std::string images = " --images " + Q(Survey() / "images");
  const CliResult no_raster = RunCli("locate --quiet" + images + " --satellite " +
                                     Q(Root() / "missing.tif") + " --out " + Q(Root() / "o"));
  EXPECT_EQ(no_raster.code, 3) << no_raster.out;
  EXPECT_NE(no_raster.out.find("missing.tif"), std::string::npos);
  const CliResult not_raster = RunCli("locate --quiet" + images + " --satellite " +
                                      Q(Survey() / "truth.json") + " --out " + Q(Root() / "o"));
  EXPECT_EQ(not_raster.code, 3) << not_raster.out;
  const std::string sat =
      " --satellite " + Q(Survey() / "satellite.tif") + " --out " + Q(Root() / "o");
  EXPECT_EQ(RunCli("locate --quiet" + images + sat + " --prior-lat 38.9").code, 2);
  EXPECT_EQ(RunCli("locate --quiet" + images + sat + " --prior-radius-m 100").code, 2);
  EXPECT_EQ(RunCli("locate --quiet" + images + sat + " --camera-params 500,320,240").code, 2);
  EXPECT_EQ(RunCli("locate --quiet" + images + sat + " --camera PINHOLE").code, 2);
  EXPECT_EQ(RunCli("locate --quiet" + images + sat + " --camera PINHOLE --camera-params 1,2").code,
            2);  // PINHOLE takes 4
  EXPECT_EQ(RunCli("locate --quiet" + images + sat + " --pitch-deg 10").code, 2);
  EXPECT_EQ(RunCli("locate --quiet" + images + sat + " --no-such-flag").code, 2);
  const CliResult empty = RunCli("locate --quiet --images " + Q(Root()) + sat);
  EXPECT_EQ(empty.code, 3) << empty.out;
  const CliResult help = RunCli("locate --help");
  EXPECT_EQ(help.code, 0);
  EXPECT_NE(help.out.find("--gps-radius-m"), std::string::npos);
  EXPECT_NE(help.out.find("--gps-radius-m FLOAT=30"), std::string::npos) << help.out;
}

TEST(LocateView, ViewFromCamTiltsTheAxisForwardAndRollsItLeft) {
  const Eigen::Matrix3d level = ViewFromCam(0, 0);
  EXPECT_TRUE(level.isApprox(Eigen::Matrix3d::Identity(), 1e-15));
  // Tilted forward 10 degrees: the optical axis leans towards the image top
  // (view -y); the view's straight-down ray lands below the photo's centre.
  const Eigen::Matrix3d tilted = ViewFromCam(10, 0);
  const double s = std::sin(RadFromDeg(10)), c = std::cos(RadFromDeg(10));
  EXPECT_TRUE(tilted.col(2).isApprox(Eigen::Vector3d(0, -s, c), 1e-12));
  EXPECT_TRUE((tilted.transpose() * tilted).isApprox(Eigen::Matrix3d::Identity(), 1e-12));
  StabilisedView view;
  view.focal_px = 500;
  view.principal_px = Eigen::Vector2d(320, 240);
  view.view_from_cam = tilted;
  const Eigen::Vector2d down = CamNormalisedFromView(view, view.principal_px);
  EXPECT_NEAR(down.x(), 0.0, 1e-12);
  EXPECT_NEAR(down.y(), std::tan(RadFromDeg(10)), 1e-12);
  // Rolled 5 degrees (DJI: the camera's right side down): the axis leans
  // towards the image's left (view -x), as core/gimbal.h's attitude says.
  EXPECT_LT(ViewFromCam(0, 5).col(2).x(), -0.08);
  const Eigen::Matrix3d enu_from_view = EnuFromCamera(GimbalAngles{30.0, -90.0, 0.0});
  EXPECT_TRUE((enu_from_view * ViewFromCam(4, -3))
                  .isApprox(EnuFromCamera(GimbalAngles{30.0, -86.0, -3.0}), 1e-12));
}

TEST(LocateView, StabilisedViewOfANadirPinholeIsThePhotoItself) {
  ImageU8 photo(64, 48, 3);
  for (int y = 0; y < 48; ++y)
    for (int x = 0; x < 64; ++x) photo.Pixel(x, y)[0] = static_cast<uint8_t>(x * 3 + y);
  Camera camera;
  camera.width = 64;
  camera.height = 48;
  camera.params = {50.0, 32.0, 24.0};
  const StabilisedView view = MakeStabilisedView(photo, camera, 0, 0, 1024);
  ASSERT_EQ(view.image.width, 64);
  EXPECT_EQ(view.image.Pixel(10, 20)[0], photo.Pixel(10, 20)[0]);
  EXPECT_EQ(view.mask.Pixel(10, 20)[0], 255);
  // Tilted 20 degrees forward, the photo sees further towards the top: the
  // view's bottom rows (straight below and behind) are outside it, masked out.
  const StabilisedView tilted = MakeStabilisedView(photo, camera, 20, 0, 1024);
  EXPECT_EQ(tilted.mask.Pixel(32, 0)[0], 255);
  EXPECT_EQ(tilted.mask.Pixel(32, 47)[0], 0);
}

TEST(LocateCapture, ExifDateTimesAreSecondsSinceTheEpoch) {
  EXPECT_EQ(SecondsFromExifDateTime("1970:01:02 00:00:01"), 86401.0);
  EXPECT_EQ(SecondsFromExifDateTime("2026:06:21 10:00:02"), 1782036002.0);
  EXPECT_FALSE(SecondsFromExifDateTime("2026-06-21").has_value());
  EXPECT_FALSE(SecondsFromExifDateTime("2026:13:21 10:00:02").has_value());
}

}  // namespace
}  // namespace geoalign

namespace geoalign {
namespace {

// A track of fixes 2 s apart (ENU metres around a real place), sigma 1.5 m.
LocateReport TrackOf(const std::vector<Eigen::Vector2d>& en) {
  const LocalEnu enu(50.82, -0.14, 0.0);
  LocateReport report;
  for (size_t i = 0; i < en.size(); ++i) {
    LocatedPhoto p;
    p.name = "p" + std::to_string(i);
    p.status = "ok";
    p.capture_time_s = 1000.0 + 2.0 * static_cast<double>(i);
    const Eigen::Vector3d llh = enu.Wgs84FromEnu(Eigen::Vector3d(en[i].x(), en[i].y(), 0.0));
    p.lat = llh.x();
    p.lon = llh.y();
    p.sigma_m = 1.5;
    report.photos.push_back(p);
  }
  report.num_ok = static_cast<int>(en.size());
  return report;
}

TEST(LocateTrack, AFixInconsistentWithItsNeighboursIsFlaggedNotMoved) {
  // A straight line at 6 m/s with 1 m of scatter, one fix 30 m off to the side.
  std::vector<Eigen::Vector2d> en;
  for (int i = 0; i < 10; ++i) en.emplace_back(12.0 * i, (i % 2 ? 1.0 : -1.0));
  en[5].y() += 30.0;
  LocateReport report = TrackOf(en);
  const double lat5 = report.photos[5].lat;
  const TrackSmoothingReport r = SmoothTrack(TrackSmoothingOptions{}, &report);
  EXPECT_EQ(r.num_checked, 10);
  EXPECT_EQ(r.num_flagged, 1);
  EXPECT_EQ(report.photos[5].status, "rejected");
  EXPECT_NE(report.photos[5].reason.find("inconsistent with its neighbours"), std::string::npos);
  EXPECT_EQ(report.photos[5].lat, lat5);  // flagged, not moved
  ASSERT_TRUE(report.photos[5].track_residual_m.has_value());
  EXPECT_GT(*report.photos[5].track_residual_m, 20.0);
  EXPECT_EQ(report.num_ok, 9);
  EXPECT_EQ(report.num_rejected, 1);
  for (int i : {0, 4, 6, 9}) {
    EXPECT_EQ(report.photos[static_cast<size_t>(i)].status, "ok") << i;
    EXPECT_LT(*report.photos[static_cast<size_t>(i)].track_residual_m, 3.0) << i;
  }
}

TEST(LocateTrack, ATurnAtTheEndOfALineIsNoOutlier) {
  // Out along a line, 25 m across, back along the next (a survey grid).
  std::vector<Eigen::Vector2d> en;
  for (int i = 0; i < 6; ++i) en.emplace_back(12.0 * i, 0.0);
  en.emplace_back(66.0, 12.5);
  for (int i = 5; i >= 0; --i) en.emplace_back(12.0 * i, 25.0);
  LocateReport report = TrackOf(en);
  const TrackSmoothingReport r = SmoothTrack(TrackSmoothingOptions{}, &report);
  EXPECT_EQ(r.num_checked, 13);
  EXPECT_EQ(r.num_flagged, 0);
  // Too short a track is not checked; disabled checks nothing.
  LocateReport short_track = TrackOf({{0, 0}, {12, 0}, {60, 40}});
  EXPECT_EQ(SmoothTrack(TrackSmoothingOptions{}, &short_track).num_checked, 0);
  TrackSmoothingOptions off;
  off.enabled = false;
  LocateReport again = TrackOf(en);
  EXPECT_EQ(SmoothTrack(off, &again).num_checked, 0);
}

}  // namespace
}  // namespace geoalign
