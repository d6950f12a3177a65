// Localisation benchmark (not a test): `geoalign locate`'s library on a
// generated survey with known truth (synth/, the `test` preset's world and
// camera, more photos, GPS noise of a chosen sigma), in two tiers:
//   gps     each photo's own EXIF GPS as its prior (GNSS correction): the
//           fixes' error against truth beside the GNSS error alone;
//   denied  no GPS: an area prior (300 m) for the first photo, then the
//           sequence (the previous fix, the window growing with time).
// Per tier: share localised, median / p90 horizontal error of the fixes,
// wrong fixes (ok but more than 10 m off), median sigma_m and the share of
// fixes within 2 sigma_m of the truth (the error bars' calibration), time
// per photo.
//
// Beside each tier, timed in the same run, the field's plain baseline (the
// quadcopter report's method, OpenCV only, every photo on its own): CLAHE on
// the photo and on the satellite window of the same prior (gps: the photo's
// EXIF GPS with --gps-radius-m; denied: the area prior, for every photo), both
// brought to one ground resolution from the flight's nominal altitude and the
// EXIF focal, ORB (4000 photo / 5000 window features), Hamming kNN 2 with
// ratio 0.8, a RANSAC homography (5 px), located with >= 15 inliers and the
// photo centre inside the window; the photo centre through the homography and
// the raster's geotransform is the fix (its error against the camera
// position, as for geoalign).
//
//   bench_locate [--images N] [--gps-noise-m S] [--gps-radius-m R] [--seed S]
//                [--tiers gps,denied] [--survey DIR (reuse)] [--out DIR] [--threads T]
//                [--resection] [--xmp none|dji] [--no-baseline]
// A bad-GNSS tier: --gps-noise-m 25 --gps-radius-m 90 (the window about 3
// sigma of the noise); an attitude tier: --xmp dji (gimbal angles and
// RelativeAltitude in the photos, with their noise and bias).
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include <opencv2/calib3d.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "bench/bench_util.h"
#include "core/json_io.h"
#include "georef/dem.h"
#include "georef/geodesy.h"
#include "georef/raster.h"
#include "locate/locate.h"
#include "register/image_util.h"
#include "synth/survey.h"

using namespace geoalign;
using geoalign::bench::CpuSeconds;
namespace fs = std::filesystem;

namespace {

struct BenchArgs {
  int images = 30;
  double gps_noise_m = 4.0;
  double gps_radius_m = 30.0;
  uint64_t seed = 11;
  std::string tiers = "gps,denied";
  std::string survey;
  std::string out = "/tmp/bench_locate";
  int threads = 0;
  bool resection = false;
  bool baseline = true;      // --no-baseline: geoalign only
  std::string xmp = "none";  // synth --xmp: "dji" writes gimbal attitude and RelativeAltitude
};

BenchArgs ParseArgs(int argc, char** argv) {
  BenchArgs a;
  for (int i = 1; i < argc; i += 2) {
    const std::string k = argv[i];
    if (k == "--resection") {
      a.resection = true;
      --i;
      continue;
    }
    if (k == "--no-baseline") {
      a.baseline = false;
      --i;
      continue;
    }
    const std::string v = i + 1 < argc ? argv[i + 1] : "";
    if (k == "--images")
      a.images = std::atoi(v.c_str());
    else if (k == "--gps-noise-m")
      a.gps_noise_m = std::atof(v.c_str());
    else if (k == "--gps-radius-m")
      a.gps_radius_m = std::atof(v.c_str());
    else if (k == "--seed")
      a.seed = std::strtoull(v.c_str(), nullptr, 10);
    else if (k == "--tiers")
      a.tiers = v;
    else if (k == "--survey")
      a.survey = v;
    else if (k == "--out")
      a.out = v;
    else if (k == "--xmp")
      a.xmp = v;
    else if (k == "--threads")
      a.threads = std::atoi(v.c_str());
    else {
      std::fprintf(stderr, "bench_locate: unknown option %s\n", k.c_str());
      std::exit(2);
    }
  }
  return a;
}

fs::path MakeSurvey(const BenchArgs& a) {
  if (!a.survey.empty()) return a.survey;
  SynthSurveyOptions o;
  ApplySynthOptionsJson(ReadJsonFile(FindSynthPreset("test")), &o);
  o.out_dir = (fs::path(a.out) / "survey").string();
  o.seed = a.seed;
  o.flight.num_images = a.images;
  o.gps_noise_m = a.gps_noise_m;
  o.xmp = a.xmp;
  o.num_threads = a.threads;
  const auto t0 = std::chrono::steady_clock::now();
  GenerateSynthSurvey(o);
  std::printf("survey: %d photos, GPS noise %.1f m per axis, XMP %s, made in %.1f s: %s\n",
              a.images, a.gps_noise_m, a.xmp.c_str(),
              std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(),
              o.out_dir.c_str());
  return o.out_dir;
}

double Percentile(std::vector<double> v, double q) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<size_t>(std::lround(q * (v.size() - 1))))];
}

double HorizontalM(double lat0, double lon0, double lat, double lon) {
  const LocalEnu enu(lat0, lon0, 0.0);
  return enu.EnuFromWgs84(lat, lon, 0.0).head<2>().norm();
}

const Json& TruthOf(const Json& truth, const std::string& name) {
  for (const Json& t : truth["images"])
    if (t["name"] == name) return t;
  std::fprintf(stderr, "bench_locate: no truth for %s\n", name.c_str());
  std::exit(1);
}

// The field's plain baseline (see the top): ORB + homography per photo.
struct OrbBaseline {
  cv::Ptr<cv::ORB> photo_orb = cv::ORB::create(4000);
  cv::Ptr<cv::ORB> window_orb = cv::ORB::create(5000);
  cv::Ptr<cv::CLAHE> clahe = cv::createCLAHE(2.0, cv::Size(8, 8));
  cv::BFMatcher matcher{cv::NORM_HAMMING};

  cv::Mat Equalised(const cv::Mat& bgr) const {
    cv::Mat grey = bgr.channels() == 3 ? GreyOf(bgr) : bgr, out;
    clahe->apply(grey, out);
    return out;
  }

  // The satellite window (full-resolution pixels, clamped to the raster)
  // reaching `reach_px` around `prior_px`; empty when too small.
  static cv::Rect WindowAround(const GeoRaster& sat, const Eigen::Vector2d& prior_px,
                               double reach_px) {
    const int x0 = std::max(0, static_cast<int>(std::floor(prior_px.x() - reach_px)));
    const int y0 = std::max(0, static_cast<int>(std::floor(prior_px.y() - reach_px)));
    const int x1 = std::min(sat.Width(), static_cast<int>(std::ceil(prior_px.x() + reach_px)));
    const int y1 = std::min(sat.Height(), static_cast<int>(std::ceil(prior_px.y() + reach_px)));
    if (x1 - x0 < 32 || y1 - y0 < 32) return {};
    return {x0, y0, x1 - x0, y1 - y0};
  }

  // The satellite pixel the photo's centre lands on; false when a gate fails.
  // Both images are brought to work_gsd = max(photo GSD, half the satellite's).
  bool Locate(const cv::Mat& photo, double photo_gsd_m, const GeoRaster& sat,
              const Eigen::Vector2d& prior_px, double radius_m, Eigen::Vector2d* sat_px) const {
    const double sat_gsd = sat.GroundGsdAt(prior_px);
    const double work_gsd = std::max(photo_gsd_m, sat_gsd / 2);
    const double reach_m = radius_m + 0.5 * std::hypot(photo.cols, photo.rows) * photo_gsd_m;
    const cv::Rect r = WindowAround(sat, prior_px, reach_m / sat_gsd);
    if (r.empty()) return false;
    const double up = sat_gsd / work_gsd, down = photo_gsd_m / work_gsd;
    cv::Mat window = MatFromImageU8(sat.Read(r.x, r.y, r.width, r.height, r.width, r.height).image);
    cv::resize(window, window, cv::Size(), up, up, cv::INTER_LINEAR);
    cv::Mat query;
    cv::resize(photo, query, cv::Size(), down, down, cv::INTER_AREA);
    std::vector<cv::KeyPoint> query_kp, window_kp;
    cv::Mat query_desc, window_desc;
    photo_orb->detectAndCompute(Equalised(query), cv::noArray(), query_kp, query_desc);
    window_orb->detectAndCompute(Equalised(window), cv::noArray(), window_kp, window_desc);
    if (query_kp.size() < 15 || window_kp.size() < 15) return false;
    std::vector<std::vector<cv::DMatch>> knn;
    matcher.knnMatch(query_desc, window_desc, knn, 2);
    std::vector<cv::Point2f> from_query, from_window;
    from_query.reserve(knn.size());
    from_window.reserve(knn.size());
    for (const auto& m : knn) {
      if (m.size() == 2 && m[0].distance < 0.8f * m[1].distance) {
        from_query.push_back(query_kp[m[0].queryIdx].pt);
        from_window.push_back(window_kp[m[0].trainIdx].pt);
      }
    }
    if (from_query.size() < 15) return false;
    cv::Mat inliers;
    cv::theRNG().state = 1;  // reproducible, whatever ran before
    const cv::Mat window_from_query =
        cv::findHomography(from_query, from_window, cv::RANSAC, 5.0, inliers);
    if (window_from_query.empty() || cv::countNonZero(inliers) < 15) return false;
    // Pixel centres: OpenCV's resize keeps corner coordinates (index + 0.5) in proportion.
    const std::vector<cv::Point2f> centre{
        cv::Point2f(static_cast<float>(0.5 * photo.cols * down - 0.5),
                    static_cast<float>(0.5 * photo.rows * down - 0.5))};
    std::vector<cv::Point2f> mapped;
    cv::perspectiveTransform(centre, mapped, window_from_query);
    const cv::Point2f c = mapped[0];
    if (!(c.x >= 0 && c.y >= 0 && c.x < window.cols && c.y < window.rows)) return false;
    *sat_px = Eigen::Vector2d(r.x + (c.x + 0.5) / up - 0.5, r.y + (c.y + 0.5) / up - 0.5);
    return true;
  }
};

struct BaselineFigures {
  std::vector<double> errors;  // of the located photos, horizontal m
  int photos = 0, located = 0, wrong = 0;
  double cpu_s = 0;
};

// The baseline on every photo of the survey with the tier's prior.
BaselineFigures RunBaseline(const std::string& tier, const fs::path& survey, const Json& truth,
                            const GeoRaster& satellite, const BenchArgs& a) {
  OrbBaseline orb;
  // The flight's nominal height over the EXIF focal (what a pilot knows).
  const double photo_gsd_m =
      truth["flight"]["altitude_m"].get<double>() / truth["camera"]["params"][0].get<double>();
  const std::vector<fs::path> photos = ListPhotos(survey / "images");
  BaselineFigures f;
  f.errors.reserve(photos.size());
  for (const fs::path& path : photos) {
    const Json& t = TruthOf(truth, path.filename().string());
    ++f.photos;
    LatLon prior{truth["origin"]["lat"].get<double>(), truth["origin"]["lon"].get<double>()};
    double radius_m = 300;
    if (tier == "gps") {
      if (!t["exif_gps"].is_object()) continue;
      prior = {t["exif_gps"]["lat"].get<double>(), t["exif_gps"]["lon"].get<double>()};
      radius_m = a.gps_radius_m;
    }
    const double cpu0 = CpuSeconds();
    const cv::Mat photo = cv::imread(path.string(), cv::IMREAD_COLOR);
    Eigen::Vector2d sat_px;
    const bool ok =
        !photo.empty() &&
        orb.Locate(photo, photo_gsd_m, satellite,
                   satellite.PixelFromCrs(satellite.CrsFromWgs84(prior)), radius_m, &sat_px);
    f.cpu_s += CpuSeconds() - cpu0;
    if (!ok) continue;
    const LatLon fix = satellite.Wgs84FromPixel(sat_px);
    const double e = HorizontalM(t["lat"].get<double>(), t["lon"].get<double>(), fix.lat, fix.lon);
    f.errors.push_back(e);
    ++f.located;
    f.wrong += e > 10.0;
  }
  return f;
}

void PrintBaseline(const BaselineFigures& f) {
  std::printf(
      "  ORB+H located %3d/%d (%5.1f%%)  error median %5.2f m  p90 %5.2f m  wrong(>10 m) %d  "
      "cpu %.2f s/photo\n",
      f.located, f.photos, f.photos ? 100.0 * f.located / f.photos : 0.0, Percentile(f.errors, 0.5),
      Percentile(f.errors, 0.9), f.wrong, f.photos ? f.cpu_s / f.photos : 0.0);
}

void RunTier(const std::string& tier, const fs::path& survey, const Json& truth,
             const BenchArgs& a) {
  LocateOptions options;
  options.gps_radius_m = a.gps_radius_m;
  options.resection = a.resection;
  options.registration.num_threads = a.threads;
  options.registration.features.num_threads = a.threads;
  if (tier == "denied") {
    options.use_gps_prior = false;
    options.prior_lat = truth["origin"]["lat"].get<double>();
    options.prior_lon = truth["origin"]["lon"].get<double>();
    options.prior_radius_m = 300;
  }
  const auto satellite = GeoRaster::Open((survey / "satellite.tif").string());
  const auto dem = DemRaster::Open((survey / "dem.tif").string(), DemOptions{"ellipsoid"});
  const auto t0 = std::chrono::steady_clock::now();
  const double cpu0 = CpuSeconds();
  const LocateReport report =
      LocatePhotos(ListPhotos(survey / "images"), *satellite, dem.get(), options);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const double cpu = CpuSeconds() - cpu0;
  std::vector<double> errors, gnss, sigmas;
  int wrong = 0, within_2_sigma = 0;
  for (const LocatedPhoto& p : report.photos) {
    const Json& t = TruthOf(truth, p.name);
    const double lat = t["lat"].get<double>(), lon = t["lon"].get<double>();
    if (t["exif_gps"].is_object())
      gnss.push_back(HorizontalM(lat, lon, t["exif_gps"]["lat"].get<double>(),
                                 t["exif_gps"]["lon"].get<double>()));
    if (!p.ok()) continue;
    const double e = HorizontalM(lat, lon, p.lat, p.lon);
    errors.push_back(e);
    sigmas.push_back(p.sigma_m);
    wrong += e > 10.0;
    within_2_sigma += e <= 2.0 * p.sigma_m;
  }
  const size_t n = report.photos.size();
  std::printf(
      "%-7s localised %3d/%zu (%5.1f%%)  error median %5.2f m  p90 %5.2f m  wrong(>10 m) %d  "
      "sigma median %4.2f m  within 2 sigma %5.1f%%  %.2f s/photo (cpu %.2f s)",
      tier.c_str(), report.num_ok, n, 100.0 * report.num_ok / n, Percentile(errors, 0.5),
      Percentile(errors, 0.9), wrong, Percentile(sigmas, 0.5),
      errors.empty() ? 0.0 : 100.0 * within_2_sigma / static_cast<double>(errors.size()), wall / n,
      cpu / n);
  if (tier == "gps" && !gnss.empty())
    std::printf("  | GNSS alone: median %5.2f m  p90 %5.2f m", Percentile(gnss, 0.5),
                Percentile(gnss, 0.9));
  std::printf("\n");
  if (a.baseline) PrintBaseline(RunBaseline(tier, survey, truth, *satellite, a));
}

}  // namespace

int main(int argc, char** argv) {
  if (argc > 1 && (!std::strcmp(argv[1], "--help") || !std::strcmp(argv[1], "-h"))) {
    std::printf(
        "bench_locate [--images N=30] [--gps-noise-m S=4] [--gps-radius-m R=30] [--seed S=11]\n"
        "             [--tiers gps,denied] [--survey DIR] [--out DIR=/tmp/bench_locate] "
        "[--threads T] [--resection] [--xmp none|dji] [--no-baseline]\n");
    return 0;
  }
  const BenchArgs a = ParseArgs(argc, argv);
  try {
    const fs::path survey = MakeSurvey(a);
    const Json truth = ReadJsonFile(survey / "truth.json");
    std::string tiers = a.tiers + ",";
    for (size_t p = 0; (p = tiers.find(',')) != std::string::npos; tiers.erase(0, p + 1)) {
      const std::string tier = tiers.substr(0, p);
      if (tier == "gps" || tier == "denied")
        RunTier(tier, survey, truth, a);
      else if (!tier.empty())
        std::fprintf(stderr, "bench_locate: unknown tier %s\n", tier.c_str());
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
  return 0;
}
