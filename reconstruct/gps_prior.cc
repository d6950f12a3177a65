#include "reconstruct/gps_prior.h"

#include <algorithm>
#include <cmath>

#include "core/error.h"
#include "core/estimators.h"
#include "core/ransac.h"
#include "core/umeyama.h"

namespace geoalign {

namespace {

// enu_from_leveled with the rotation about the vertical only: a 2D
// similarity on (x, y) (core Umeyama) and the height shift as the mean.
struct LeveledSim3Estimator {
  using X = Eigen::Vector3d;
  using Y = Eigen::Vector3d;
  using Model = Sim3;
  static constexpr int kMinNumSamples = 2;

  bool Estimate(const std::vector<X>& x, const std::vector<Y>& y, Model* m) const {
    std::vector<Eigen::Vector2d> a, b;
    for (size_t i = 0; i < x.size(); ++i) {
      a.push_back(x[i].head<2>());
      b.push_back(y[i].head<2>());
    }
    const auto s2 = EstimateSim2Umeyama(a, b, /*estimate_scale=*/true);
    if (!s2) return false;
    // The height shift: the median, which one camera's altitude glitch does not move.
    std::vector<double> dz;
    for (size_t i = 0; i < x.size(); ++i) dz.push_back(y[i].z() - s2->scale * x[i].z());
    std::sort(dz.begin(), dz.end());
    const size_t h = dz.size() / 2;
    const double tz = dz.size() % 2 ? dz[h] : 0.5 * (dz[h - 1] + dz[h]);
    *m = Sim3FromSim2AboutZ(*s2, tz);
    return true;
  }
  // Horizontal: the fit is horizontal, and a camera's GPS height (noisier, and
  // moved by any residual tilt of the levelling) says nothing about its
  // horizontal fix. Judged in 3D, height errors dropped cameras whose
  // horizontal fixes were good (3 of the 15 of the synthetic test survey),
  // and that subset alone moved the scale by 2.8%.
  double Residual(const X& x, const Y& y, const Model& m) const {
    return (m * x - y).head<2>().norm();
  }
};

}  // namespace

namespace {
constexpr double kWgs84A = 6378137.0;
constexpr double kWgs84F = 1.0 / 298.257223563;
constexpr double kWgs84E2 = kWgs84F * (2.0 - kWgs84F);
}  // namespace

Eigen::Vector3d EcefFromLla(double lat_deg, double lon_deg, double h_m) {
  const double lat = RadFromDeg(lat_deg), lon = RadFromDeg(lon_deg);
  const double s = std::sin(lat), c = std::cos(lat);
  const double n = kWgs84A / std::sqrt(1.0 - kWgs84E2 * s * s);
  return Eigen::Vector3d((n + h_m) * c * std::cos(lon), (n + h_m) * c * std::sin(lon),
                         (n * (1.0 - kWgs84E2) + h_m) * s);
}

Rigid3 EnuFromEcef(double origin_lat_deg, double origin_lon_deg, double origin_h_m) {
  const double lat = RadFromDeg(origin_lat_deg), lon = RadFromDeg(origin_lon_deg);
  const double sl = std::sin(lat), cl = std::cos(lat), so = std::sin(lon), co = std::cos(lon);
  Eigen::Matrix3d r;
  r << -so, co, 0.0,           // east
      -sl * co, -sl * so, cl,  // north
      cl * co, cl * so, sl;    // up
  const Eigen::Vector3d origin = EcefFromLla(origin_lat_deg, origin_lon_deg, origin_h_m);
  return Rigid3(Eigen::Quaterniond(r), -(r * origin));
}

bool GpsPriorOptions::IsValid(std::string* error) const {
  if (!(inlier_threshold_m > 0)) return *error = "gps inlier_threshold_m must be > 0", false;
  if (min_num_cameras < 3) return *error = "gps min_num_cameras must be >= 3", false;
  if (!(min_inlier_fraction > 0 && min_inlier_fraction <= 1)) {
    return *error = "gps min_inlier_fraction must be in (0, 1]", false;
  }
  if (!(min_extent_m >= 0)) return *error = "gps min_extent_m must be >= 0", false;
  if (!(noise_sigmas >= 0)) return *error = "gps noise_sigmas must be >= 0", false;
  return true;
}

namespace {

// The least-squares sigma of the fit's scale: independent horizontal errors
// of sigma per axis (from the inliers' residuals over 2n - 4 degrees of
// freedom: the levelled similarity's scale, heading and shift) over the
// inliers' spread in metres.
double ScaleSigmaRel(const std::vector<Eigen::Vector3d>& leveled, const std::vector<char>& inlier,
                     double scale, double residual_ss_m2) {
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  int n = 0;
  for (size_t i = 0; i < leveled.size(); ++i) {
    if (!inlier[i]) continue;
    mean += leveled[i].head<2>();
    ++n;
  }
  if (n < 3) return 0.0;
  mean /= n;
  double spread_m2 = 0.0;
  for (size_t i = 0; i < leveled.size(); ++i) {
    if (inlier[i]) spread_m2 += (scale * (leveled[i].head<2>() - mean)).squaredNorm();
  }
  const double sigma_axis_m = std::sqrt(residual_ss_m2 / (2.0 * n - 4.0));
  return spread_m2 > 0 ? sigma_axis_m / std::sqrt(spread_m2) : 0.0;
}

}  // namespace

GpsPriorReport FitGpsPrior(const std::vector<Eigen::Vector3d>& leveled_centers,
                           const std::vector<Eigen::Vector3d>& lat_lon_alt,
                           const GpsPriorOptions& options) {
  GpsPriorReport report;
  std::string error;
  if (!options.IsValid(&error)) {
    report.reason = error;
    return report;
  }
  const int n = static_cast<int>(std::min(leveled_centers.size(), lat_lon_alt.size()));
  report.num_cameras = n;
  if (n < options.min_num_cameras) {
    report.reason = "only " + std::to_string(n) + " registered cameras with GPS";
    return report;
  }
  // Origin: the mean fix (lat/lon average is fine over a flight).
  Eigen::Vector3d mean_lla = Eigen::Vector3d::Zero();
  for (int i = 0; i < n; ++i) mean_lla += lat_lon_alt[i];
  mean_lla /= n;
  report.origin_lat_deg = mean_lla.x();
  report.origin_lon_deg = mean_lla.y();
  report.origin_h_m = mean_lla.z();
  const Rigid3 enu_from_ecef = EnuFromEcef(mean_lla.x(), mean_lla.y(), mean_lla.z());
  std::vector<Eigen::Vector3d> enu(n), src(leveled_centers.begin(), leveled_centers.begin() + n);
  Eigen::Vector2d lo(1e300, 1e300), hi(-1e300, -1e300);
  for (int i = 0; i < n; ++i) {
    enu[i] =
        enu_from_ecef * EcefFromLla(lat_lon_alt[i].x(), lat_lon_alt[i].y(), lat_lon_alt[i].z());
    lo = lo.cwiseMin(enu[i].head<2>());
    hi = hi.cwiseMax(enu[i].head<2>());
  }
  report.extent_m = (hi - lo).norm();
  if (report.extent_m < options.min_extent_m) {
    report.reason = "GPS positions span only " + std::to_string(report.extent_m) + " m";
    return report;
  }
  RansacOptions ransac;
  ransac.max_error = options.inlier_threshold_m;
  ransac.max_num_trials = 2000;
  // The model is levelled: fit scale, heading and shift only, so that noisy
  // GPS altitudes over a small flight cannot tilt the prior (a tilt of a few
  // degrees moves the ground height under the render by metres).
  auto result = Ransac<LeveledSim3Estimator>(ransac, src, enu);
  report.inlier_threshold_m = options.inlier_threshold_m;
  if (result.success && options.noise_sigmas > 0) {
    NoiseInlierOptions noise;
    noise.dims = 2;
    noise.sigmas = options.noise_sigmas;
    const NoiseInlierReport widened =
        RansacInliersByNoise(LeveledSim3Estimator(), src, enu, options.inlier_threshold_m, noise,
                             &result.model, &result.inlier_mask);
    result.num_inliers = widened.num_inliers;
    report.inlier_threshold_m = widened.threshold;
  }
  const int min_inliers = std::max(
      3, static_cast<int>(std::ceil(options.min_inlier_fraction * static_cast<double>(n))));
  if (!result.success || result.num_inliers < min_inliers) {
    report.reason = "no consistent similarity: " + std::to_string(result.num_inliers) + " of " +
                    std::to_string(n) + " cameras agree within " +
                    std::to_string(options.inlier_threshold_m) +
                    " m (collinear flight or bad GPS?)";
    report.num_inliers = result.num_inliers;
    return report;
  }
  report.enu_from_leveled = result.model;
  report.num_inliers = result.num_inliers;
  report.scale = result.model.scale;
  std::vector<double> inlier_res;
  double ss = 0.0;
  // The means (georef/ takes the ground height from them) leave out the
  // inliers whose height is off by more than the threshold (an altitude
  // glitch); all inliers when that leaves none.
  int num_in_height = 0;
  for (int pass = 0; pass < 2 && num_in_height == 0; ++pass) {
    for (int i = 0; i < n; ++i) {
      const bool height_ok =
          std::abs((result.model * src[i] - enu[i]).z()) <= options.inlier_threshold_m;
      if (result.inlier_mask[i] && (height_ok || pass == 1)) {
        report.camera_mean_leveled += src[i];
        report.camera_mean_enu += enu[i];
        ++num_in_height;
      }
    }
  }
  report.camera_mean_leveled /= static_cast<double>(num_in_height);
  report.camera_mean_enu /= static_cast<double>(num_in_height);
  for (int i = 0; i < n; ++i) {
    const double r = LeveledSim3Estimator().Residual(src[i], enu[i], result.model);
    report.residuals_m.push_back(r);
    if (result.inlier_mask[i]) {
      inlier_res.push_back(r);
      ss += r * r;
    }
  }
  report.rms_residual_m = std::sqrt(ss / inlier_res.size());
  report.scale_sigma_rel = ScaleSigmaRel(src, result.inlier_mask, result.model.scale, ss);
  report.max_residual_m = *std::max_element(inlier_res.begin(), inlier_res.end());
  std::nth_element(inlier_res.begin(), inlier_res.begin() + inlier_res.size() / 2,
                   inlier_res.end());
  report.median_residual_m = inlier_res[inlier_res.size() / 2];
  const Eigen::Vector3d y_enu = result.model.rotation * Eigen::Vector3d::UnitY();
  report.heading_deg = WrapDegrees360(DegFromRad(std::atan2(y_enu.x(), y_enu.y())));
  // Diagnostic only: how far an unconstrained Sim3 would tilt levelled +Z
  // from up (ground slope, a domed model, or GPS altitude noise).
  const auto free_fit = Ransac<Sim3Estimator>(ransac, src, enu);
  if (free_fit.success) {
    const Eigen::Vector3d z_enu = free_fit.model.rotation * Eigen::Vector3d::UnitZ();
    report.tilt_deg = DegFromRad(std::acos(std::clamp(z_enu.z(), -1.0, 1.0)));
  }
  report.success = true;
  return report;
}

Json JsonFromGpsPriorReport(const GpsPriorReport& r) {
  Json j;
  j["status"] = r.success ? "ok" : "failed";
  j["reason"] = r.reason;
  j["frame"] = "enu_from_leveled";
  j["enu_from_leveled"] = JsonFromSim3(r.enu_from_leveled);
  j["enu_origin"] = {{"lat", r.origin_lat_deg},
                     {"lon", r.origin_lon_deg},
                     {"h", r.origin_h_m},
                     {"height_datum", r.height_datum}};
  j["scale_m_per_unit"] = r.scale;
  j["heading_deg"] = r.heading_deg;
  j["tilt_deg"] = r.tilt_deg;
  j["scale_sigma_rel"] = r.scale_sigma_rel;
  j["num_cameras"] = r.num_cameras;
  j["num_inliers"] = r.num_inliers;
  j["inlier_threshold_m"] = r.inlier_threshold_m;
  j["extent_m"] = r.extent_m;
  j["camera_mean_leveled"] = {r.camera_mean_leveled.x(), r.camera_mean_leveled.y(),
                              r.camera_mean_leveled.z()};
  j["camera_mean_enu"] = {r.camera_mean_enu.x(), r.camera_mean_enu.y(), r.camera_mean_enu.z()};
  j["residuals_m"] = {
      {"rms", r.rms_residual_m}, {"median", r.median_residual_m}, {"max", r.max_residual_m}};
  j["note"] = "coarse prior from EXIF GPS; not a georeference";
  return j;
}

namespace {

double OptionalNumber(const Json& j, const char* key, double fallback) {
  return j.is_object() && j.contains(key) && j[key].is_number() ? j[key].get<double>() : fallback;
}

std::optional<Eigen::Vector3d> OptionalVector3(const Json& j, const char* key) {
  if (!j.contains(key) || !j[key].is_array() || j[key].size() != 3) return std::nullopt;
  return Eigen::Vector3d(j[key][0].get<double>(), j[key][1].get<double>(), j[key][2].get<double>());
}

}  // namespace

std::optional<GpsPriorReport> GpsPriorReportFromJson(const Json& g) {
  if (g.is_null()) return std::nullopt;
  if (!g.is_object()) throw std::invalid_argument("gps_prior is not an object");
  if (g.contains("status") && g["status"] != "ok") return std::nullopt;
  GpsPriorReport r;
  r.success = true;
  if (g.contains("reason") && g["reason"].is_string()) r.reason = g["reason"].get<std::string>();
  r.enu_from_leveled =
      Sim3FromJson(RequireField(g, "enu_from_leveled"), "gps_prior.enu_from_leveled");
  const Json& o = RequireField(g, "enu_origin");
  r.origin_lat_deg = NumberField(o, "lat");
  r.origin_lon_deg = NumberField(o, "lon");
  r.origin_h_m = NumberField(o, "h");
  r.height_datum = o.contains("height_datum") && o["height_datum"].is_string()
                       ? o["height_datum"].get<std::string>()
                       : "";
  r.heading_deg = NumberField(g, "heading_deg");
  r.scale = OptionalNumber(g, "scale_m_per_unit", r.enu_from_leveled.scale);
  r.tilt_deg = OptionalNumber(g, "tilt_deg", 0);
  r.scale_sigma_rel = OptionalNumber(g, "scale_sigma_rel", 0);
  r.num_cameras = static_cast<int>(OptionalNumber(g, "num_cameras", 0));
  r.num_inliers = static_cast<int>(OptionalNumber(g, "num_inliers", 0));
  r.inlier_threshold_m = OptionalNumber(g, "inlier_threshold_m", 0);
  r.extent_m = OptionalNumber(g, "extent_m", 0);
  const Json residuals = g.contains("residuals_m") ? g["residuals_m"] : Json();
  r.rms_residual_m = OptionalNumber(residuals, "rms", 0);
  r.median_residual_m = OptionalNumber(residuals, "median", 0);
  r.max_residual_m = OptionalNumber(residuals, "max", 0);
  const auto mean_leveled = OptionalVector3(g, "camera_mean_leveled");
  const auto mean_enu = OptionalVector3(g, "camera_mean_enu");
  r.has_camera_means = mean_leveled && mean_enu;
  if (r.has_camera_means) {
    r.camera_mean_leveled = *mean_leveled;
    r.camera_mean_enu = *mean_enu;
  }
  return r;
}

std::optional<GpsPriorReport> ReadGpsPriorJson(const std::string& reconstruct_json_path) {
  const Json j = ReadJsonFile(reconstruct_json_path);
  try {
    return GpsPriorReportFromJson(j.contains("gps_prior") ? j["gps_prior"] : Json());
  } catch (const std::exception& e) {
    throw BadInput(reconstruct_json_path, e.what());
  }
}

}  // namespace geoalign
