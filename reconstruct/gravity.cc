#include "reconstruct/gravity.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <Eigen/Eigenvalues>

#include "core/estimators.h"
#include "core/format.h"
#include "core/gimbal.h"
#include "core/ransac.h"
#include "core/umeyama.h"
#include "reconstruct/gps_prior.h"

namespace geoalign {

std::string LevelUpName(LevelUp up) { return up == LevelUp::kGroundNormal ? "ground" : "auto"; }

LevelUp LevelUpFromName(const std::string& name) {
  if (name == "auto") return LevelUp::kAuto;
  if (name == "ground") return LevelUp::kGroundNormal;
  throw std::invalid_argument("unknown level-up source '" + name + "' (auto, ground)");
}

bool GravityOptions::IsValid(std::string* error) const {
  auto positive = [&](double v, const char* name) {
    if (v > 0 && std::isfinite(v)) return true;
    *error = std::string("gravity ") + name + " must be a number > 0";
    return false;
  };
  auto non_negative = [&](double v, const char* name) {
    if (v >= 0 && std::isfinite(v)) return true;
    *error = std::string("gravity ") + name + " must be a number >= 0";
    return false;
  };
  if (min_num_cameras < 4) return *error = "gravity min_num_cameras must be >= 4", false;
  if (!(min_gimbal_fraction > 0 && min_gimbal_fraction <= 1)) {
    return *error = "gravity min_gimbal_fraction must be in (0, 1]", false;
  }
  if (!(min_flight_plane_fraction > 0 && min_flight_plane_fraction <= 1)) {
    return *error = "gravity min_flight_plane_fraction must be in (0, 1]", false;
  }
  return positive(gps_inlier_threshold_m, "gps_inlier_threshold_m") &&
         non_negative(gps_noise_sigmas, "gps_noise_sigmas") &&
         positive(max_gps_sigma_deg, "max_gps_sigma_deg") &&
         non_negative(gnss_altitude_drift_m, "gnss_altitude_drift_m") &&
         non_negative(baro_altitude_drift_m, "baro_altitude_drift_m") &&
         non_negative(gnss_vertical_per_horizontal, "gnss_vertical_per_horizontal") &&
         positive(gimbal_outlier_deg, "gimbal_outlier_deg") &&
         non_negative(gimbal_bias_deg, "gimbal_bias_deg") &&
         positive(max_gimbal_sigma_deg, "max_gimbal_sigma_deg") &&
         positive(flight_plane_inlier_fraction, "flight_plane_inlier_fraction") &&
         positive(max_flight_plane_rms_fraction, "max_flight_plane_rms_fraction") &&
         non_negative(flight_altitude_hold_fraction, "flight_altitude_hold_fraction") &&
         positive(max_flight_plane_sigma_deg, "max_flight_plane_sigma_deg") &&
         positive(max_flight_plane_ground_angle_deg, "max_flight_plane_ground_angle_deg") &&
         positive(ground_normal_sigma_deg, "ground_normal_sigma_deg") &&
         positive(max_disagreement_sigmas, "max_disagreement_sigmas");
}

namespace {
double AngleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return DegFromRad(std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)));
}

// The spread of `xy` (about its mean) in its weakest horizontal direction:
// the sum of squares along it (the plane fit's normal-equation term) and
// the standard deviation. Zero for collinear points.
struct WeakestSpread {
  double sum_squares = 0.0, sigma = 0.0;
};
WeakestSpread WeakestSpreadOf(const std::vector<Eigen::Vector2d>& xy) {
  WeakestSpread w;
  if (xy.empty()) return w;
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (const auto& p : xy) mean += p;
  mean /= static_cast<double>(xy.size());
  Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
  for (const auto& p : xy) cov += (p - mean) * (p - mean).transpose();
  w.sum_squares =
      std::max(0.0, Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(cov).eigenvalues()(0));
  w.sigma = std::sqrt(w.sum_squares / static_cast<double>(xy.size()));
  return w;
}

// The slope sigma (deg) of a plane fitted to heights with independent
// scatter `rms` plus a drift of `drift` (one sigma, same units) across the
// flight: a linear drift from one side to the other is a tilt of drift over
// the full width (2 sqrt(3) standard deviations of a uniform spread).
double PlaneTiltSigmaDeg(double rms, double drift, const WeakestSpread& spread) {
  if (!(spread.sum_squares > 0) || !(spread.sigma > 0)) return 90.0;
  const double white = rms / std::sqrt(spread.sum_squares);
  const double drifting = drift / (2.0 * std::sqrt(3.0) * spread.sigma);
  return DegFromRad(std::atan(std::hypot(white, drifting)));
}
}  // namespace

GravityEstimate GravityFromGps(const std::vector<Eigen::Vector3d>& model_centers,
                               const std::vector<Eigen::Vector3d>& lat_lon_alt,
                               double altitude_drift_m, const GravityOptions& options,
                               double vertical_per_horizontal) {
  GravityEstimate g;
  g.source = "gps_vertical";
  std::string error;
  if (!options.IsValid(&error)) return g.reason = error, g;
  const int n = static_cast<int>(std::min(model_centers.size(), lat_lon_alt.size()));
  if (n < options.min_num_cameras) {
    g.reason = "only " + std::to_string(n) + " registered cameras with GPS";
    return g;
  }
  Eigen::Vector3d mean_lla = Eigen::Vector3d::Zero();
  for (int i = 0; i < n; ++i) mean_lla += lat_lon_alt[i];
  mean_lla /= n;
  const Rigid3 enu_from_ecef = EnuFromEcef(mean_lla.x(), mean_lla.y(), mean_lla.z());
  std::vector<Eigen::Vector3d> enu(n), src(model_centers.begin(), model_centers.begin() + n);
  for (int i = 0; i < n; ++i) {
    enu[i] =
        enu_from_ecef * EcefFromLla(lat_lon_alt[i].x(), lat_lon_alt[i].y(), lat_lon_alt[i].z());
  }
  RansacOptions ransac;
  ransac.max_error = options.gps_inlier_threshold_m;
  ransac.max_num_trials = 2000;
  auto fit = Ransac<Sim3Estimator>(ransac, src, enu);
  if (fit.success && options.gps_noise_sigmas > 0) {
    NoiseInlierOptions noise;
    noise.dims = 3;
    noise.sigmas = options.gps_noise_sigmas;
    fit.num_inliers =
        RansacInliersByNoise(Sim3Estimator(), src, enu, options.gps_inlier_threshold_m, noise,
                             &fit.model, &fit.inlier_mask)
            .num_inliers;
  }
  if (!fit.success || fit.num_inliers < options.min_num_cameras) {
    g.reason = "no similarity from the model to GPS: " + std::to_string(fit.num_inliers) + " of " +
               std::to_string(n) + " cameras agree";
    return g;
  }
  std::vector<Eigen::Vector3d> in_src, in_enu;
  for (int i = 0; i < n; ++i) {
    if (fit.inlier_mask[i]) in_src.push_back(src[i]), in_enu.push_back(enu[i]);
  }
  const auto refit = EstimateSim3Umeyama(in_src, in_enu);
  const Sim3 enu_from_model = refit ? *refit : fit.model;
  const int m = static_cast<int>(in_src.size());
  g.num_cameras = m;
  // Standard error of the vertical: the heights' residual sigma over the
  // horizontal spread in its weakest direction (a plane fit's slope error;
  // a narrow or collinear flight cannot say where up is), with the drift of
  // the altitudes over the flight, which the residuals cannot show (the fit
  // absorbs it as a tilt).
  std::vector<Eigen::Vector2d> xy;
  double ss_z = 0.0, ss_xy = 0.0;
  for (int i = 0; i < m; ++i) {
    xy.push_back(in_enu[i].head<2>());
    const Eigen::Vector3d r = enu_from_model * in_src[i] - in_enu[i];
    ss_z += r.z() * r.z();
    ss_xy += r.head<2>().squaredNorm();
  }
  // 7 parameters of a Sim3 over 3m coordinates; the heights carry ~ 3 of
  // them, the positions ~ 4.
  g.rms_residual = std::sqrt(ss_z / std::max(1, m - 3));
  const double horizontal_rms = std::sqrt(ss_xy / std::max(1, 2 * m - 4));
  const double height_scatter = std::max(g.rms_residual, vertical_per_horizontal * horizontal_rms);
  const WeakestSpread spread = WeakestSpreadOf(xy);
  if (!(spread.sum_squares > 0)) {
    g.reason = "GPS positions are collinear";
    g.sigma_deg = 90.0;
    return g;
  }
  g.sigma_deg = PlaneTiltSigmaDeg(height_scatter, altitude_drift_m, spread);
  g.up_model = (enu_from_model.rotation.conjugate() * Eigen::Vector3d::UnitZ()).normalized();
  if (g.sigma_deg > options.max_gps_sigma_deg) {
    g.reason = "the GPS vertical is uncertain to " + FormatFixed(g.sigma_deg, 2) +
               " deg (heights scatter by " + FormatFixed(g.rms_residual, 2) + " m and drift by " +
               FormatFixed(altitude_drift_m, 1) + " m over a spread of " +
               FormatFixed(spread.sigma, 1) + " m)";
    return g;
  }
  g.success = true;
  return g;
}

GravityEstimate GravityFromGimbal(const std::vector<GimbalObservation>& observations,
                                  int num_photos, const GravityOptions& options) {
  GravityEstimate g;
  g.source = "gimbal";
  std::string error;
  if (!options.IsValid(&error)) return g.reason = error, g;
  const int n = static_cast<int>(observations.size());
  if (n < options.min_num_cameras || n < options.min_gimbal_fraction * num_photos) {
    g.reason = std::to_string(n) + " of " + std::to_string(num_photos) +
               " registered photos carry gimbal pitch and roll";
    return g;
  }
  std::vector<Eigen::Vector3d> down(n);
  for (int i = 0; i < n; ++i) {
    down[i] = observations[i].cam_from_model.conjugate() *
              DownInCamera(GimbalAngles{0.0, observations[i].pitch_deg, observations[i].roll_deg});
  }
  // Mean direction, then once more without the photos far from it.
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& d : down) mean += d;
  if (!(mean.norm() > 1e-9)) return g.reason = "gimbal directions cancel out", g;
  mean.normalize();
  Eigen::Vector3d kept = Eigen::Vector3d::Zero();
  std::vector<double> angles;
  for (const auto& d : down) {
    if (AngleDeg(d, mean) <= options.gimbal_outlier_deg) kept += d;
  }
  if (!(kept.norm() > 1e-9)) return g.reason = "gimbal directions disagree", g;
  kept.normalize();
  double ss = 0.0;
  for (const auto& d : down) {
    const double a = AngleDeg(d, kept);
    if (a <= options.gimbal_outlier_deg) ss += a * a, ++g.num_cameras;
  }
  if (g.num_cameras < options.min_num_cameras) {
    g.reason = "only " + std::to_string(g.num_cameras) + " photos agree on the gimbal's gravity";
    return g;
  }
  g.rms_residual = std::sqrt(ss / g.num_cameras);
  g.sigma_deg = std::hypot(g.rms_residual / std::sqrt(static_cast<double>(g.num_cameras)),
                           options.gimbal_bias_deg);
  g.up_model = -kept;
  if (g.sigma_deg > options.max_gimbal_sigma_deg) {
    g.reason = "the gimbal's gravity is uncertain to " + FormatFixed(g.sigma_deg, 2) + " deg";
    return g;
  }
  g.success = true;
  return g;
}

GravityEstimate GravityFromFlightPlane(const std::vector<Eigen::Vector3d>& model_centers,
                                       const Eigen::Vector4d& ground_plane,
                                       const GravityOptions& options) {
  GravityEstimate g;
  g.source = "flight_plane";
  std::string error;
  if (!options.IsValid(&error)) return g.reason = error, g;
  const int n = static_cast<int>(model_centers.size());
  if (n < options.min_num_cameras) {
    return g.reason = "only " + std::to_string(n) + " registered cameras", g;
  }
  const Eigen::Vector3d ground_up = ground_plane.head<3>().normalized();
  const double ground_d = ground_plane[3] / ground_plane.head<3>().norm();
  std::vector<double> heights;
  heights.reserve(model_centers.size());
  for (const auto& c : model_centers) heights.push_back(ground_up.dot(c) + ground_d);
  std::nth_element(heights.begin(), heights.begin() + n / 2, heights.end());
  const double height = heights[n / 2];
  if (!(height > 0)) return g.reason = "the cameras are not above the ground", g;
  // The plane most cameras fly on (a take-off or a second altitude block
  // stays out), refined by least squares on its inliers.
  const int min_inliers = std::max(
      options.min_num_cameras, static_cast<int>(std::ceil(options.min_flight_plane_fraction * n)));
  const std::vector<int> inliers = RansacPlaneInliers(
      model_centers, options.flight_plane_inlier_fraction * height, 500, min_inliers);
  if (inliers.empty()) {
    g.reason = "fewer than " + std::to_string(min_inliers) + " of " + std::to_string(n) +
               " cameras fly on one plane: the flight was not held at one altitude";
    return g;
  }
  std::vector<Eigen::Vector3d> on_plane;
  on_plane.reserve(inliers.size());
  for (int i : inliers) on_plane.push_back(model_centers[i]);
  const std::optional<Eigen::Vector4d> plane = FitPlaneLeastSquares(on_plane);
  if (!plane) return g.reason = "the cameras are collinear", g.sigma_deg = 90.0, g;
  Eigen::Vector3d up = plane->head<3>().normalized();
  double up_d = (*plane)[3] / plane->head<3>().norm();
  if (up.dot(ground_up) < 0) up = -up, up_d = -up_d;
  g.num_cameras = static_cast<int>(on_plane.size());
  // In the plane's own frame: the scatter off it, the spread along it.
  const Eigen::Quaterniond plane_from_model =
      Eigen::Quaterniond::FromTwoVectors(up, Eigen::Vector3d::UnitZ());
  std::vector<Eigen::Vector2d> xy;
  double ss = 0.0;
  for (const auto& c : on_plane) {
    const Eigen::Vector3d p = plane_from_model * c;
    xy.push_back(p.head<2>());
    const double r = up.dot(c) + up_d;
    ss += r * r;
  }
  const double rms = std::sqrt(ss / std::max(1, g.num_cameras - 3));
  g.rms_residual = rms / height;
  g.sigma_deg =
      PlaneTiltSigmaDeg(rms, options.flight_altitude_hold_fraction * height, WeakestSpreadOf(xy));
  g.up_model = up;
  if (g.rms_residual > options.max_flight_plane_rms_fraction) {
    g.reason = "the flight was not level: the cameras scatter " +
               FormatFixed(100.0 * g.rms_residual, 2) + "% of their height off their plane";
    return g;
  }
  const double ground_angle = AngleDeg(up, ground_up);
  if (ground_angle > options.max_flight_plane_ground_angle_deg) {
    g.reason = "the cameras' plane is " + FormatFixed(ground_angle, 1) +
               " deg from the ground's: a climbing or descending flight, not a level one";
    return g;
  }
  if (g.sigma_deg > options.max_flight_plane_sigma_deg) {
    g.reason = "the flight plane is uncertain to " + FormatFixed(g.sigma_deg, 2) +
               " deg (too narrow a flight)";
    return g;
  }
  g.success = true;
  return g;
}

Sim3 LeveledFromUp(const Eigen::Vector3d& up_model, const Eigen::Vector3d& origin_model) {
  const Eigen::Quaterniond leveled_r_model =
      Eigen::Quaterniond::FromTwoVectors(up_model.normalized(), Eigen::Vector3d::UnitZ());
  return Sim3(1.0, leveled_r_model, -(leveled_r_model * origin_model));
}

namespace {

// Inverse-variance mean of the cues' directions (small angles: the weighted
// mean of unit vectors), its sigma, and the Birge ratio widening it when the
// cues scatter more than their sigmas say.
struct CombinedUp {
  Eigen::Vector3d up = Eigen::Vector3d::Zero();
  double sigma_deg = 0.0;
};
CombinedUp CombineCues(const std::vector<const GravityEstimate*>& used) {
  CombinedUp c;
  double sum_w = 0.0;
  for (const GravityEstimate* g : used) {
    const double w = 1.0 / std::max(1e-6, g->sigma_deg * g->sigma_deg);
    c.up += w * g->up_model.normalized();
    sum_w += w;
  }
  c.up.normalize();
  c.sigma_deg = 1.0 / std::sqrt(sum_w);
  if (used.size() >= 2) {
    double chi2 = 0.0;
    for (const GravityEstimate* g : used) {
      const double a = AngleDeg(g->up_model, c.up);
      chi2 += a * a / std::max(1e-12, g->sigma_deg * g->sigma_deg);
    }
    // Each cue's direction has two degrees of freedom, the mean takes two.
    const double birge = std::sqrt(chi2 / (2.0 * static_cast<double>(used.size() - 1)));
    c.sigma_deg *= std::max(1.0, birge);
  }
  return c;
}

// The cues usable for kAuto: successful and not implausibly far from the
// ground normal (more than 60 degrees is not the ground under a flight).
std::vector<const GravityEstimate*> UsableCues(const std::vector<GravityEstimate>& cues,
                                               const Eigen::Vector3d& normal,
                                               std::vector<std::string>* warnings) {
  std::vector<const GravityEstimate*> used;
  for (const GravityEstimate& g : cues) {
    if (!g.success) continue;
    if (g.up_model.dot(normal) <= 0.5) {
      warnings->push_back(g.source + " is " + FormatFixed(AngleDeg(g.up_model, normal), 1) +
                          " deg from the ground normal; not used");
      continue;
    }
    used.push_back(&g);
  }
  return used;
}

void CheckAgreement(const std::vector<const GravityEstimate*>& used, const GravityOptions& options,
                    LevelingReport* r) {
  for (size_t i = 0; i < used.size(); ++i) {
    for (size_t j = i + 1; j < used.size(); ++j) {
      const double a = AngleDeg(used[i]->up_model, used[j]->up_model);
      r->gravity_disagreement_deg = std::max(r->gravity_disagreement_deg, a);
      const double sigma = std::hypot(used[i]->sigma_deg, used[j]->sigma_deg);
      if (a > options.max_disagreement_sigmas * sigma) {
        r->cues_disagree = true;
        r->warnings.push_back("the " + used[i]->source + " and the " + used[j]->source +
                              " disagree on where up is by " + FormatFixed(a, 2) + " deg (" +
                              FormatFixed(a / sigma, 1) +
                              " sigma); the levelling's error bar is widened to cover it");
      }
    }
  }
}

}  // namespace

LevelingReport ChooseLeveling(const GroundPlaneReport& ground,
                              const std::vector<Eigen::Vector3d>& ground_inlier_points,
                              const std::vector<GravityEstimate>& cues, LevelUp mode,
                              const GravityOptions& options) {
  LevelingReport r;
  r.cues = cues;
  if (!ground.success || ground_inlier_points.empty()) {
    r.reason = "no ground plane";
    return r;
  }
  const Eigen::Vector3d normal = ground.plane.head<3>().normalized();  // towards the cameras
  std::vector<const GravityEstimate*> used;
  if (mode == LevelUp::kAuto) used = UsableCues(r.cues, normal, &r.warnings);
  if (used.empty()) {
    r.up_source = "ground_normal";
    r.up_sources = {"ground_normal"};
    r.up_model = normal;
    r.tilt_sigma_deg = options.ground_normal_sigma_deg;
    if (mode == LevelUp::kAuto) {
      r.warnings.push_back(
          "no gravity cue (flight plane, GPS vertical, gimbal) is usable: levelled on the ground "
          "normal, which is tilted against gravity by the ground's slope (taken as " +
          FormatFixed(options.ground_normal_sigma_deg, 1) +
          " deg, one sigma); the cameras' error bars carry it times their height");
    }
  } else {
    CheckAgreement(used, options, &r);
    const CombinedUp combined = CombineCues(used);
    r.up_model = combined.up;
    r.tilt_sigma_deg = combined.sigma_deg;
    for (const GravityEstimate* g : used) {
      r.up_sources.push_back(g->source);
      r.up_source += (r.up_source.empty() ? "" : "+") + g->source;
    }
  }
  for (const GravityEstimate& g : r.cues) {
    r.cue_angle_from_up_deg.push_back(g.up_model.norm() > 0 ? AngleDeg(g.up_model, r.up_model)
                                                            : -1.0);
  }
  // The ground through Z = 0 at its inlier centroid (projected on the plane).
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const auto& p : ground_inlier_points) centroid += p;
  centroid /= static_cast<double>(ground_inlier_points.size());
  centroid -= (normal.dot(centroid) + ground.plane[3] / ground.plane.head<3>().norm()) * normal;
  r.leveled_from_model = LeveledFromUp(r.up_model, centroid);
  const Eigen::Vector3d normal_leveled = r.leveled_from_model.rotation * normal;
  r.ground_slope_deg = AngleDeg(normal_leveled, Eigen::Vector3d::UnitZ());
  // The plane's normal leans towards where the ground falls.
  const Eigen::Vector2d lean = normal_leveled.head<2>();
  if (lean.norm() > 1e-12) r.ground_downhill_leveled = lean.normalized();
  r.success = true;
  return r;
}

Json JsonFromGravityOptions(const GravityOptions& o) {
  return {{"gps_inlier_threshold_m", o.gps_inlier_threshold_m},
          {"gps_noise_sigmas", o.gps_noise_sigmas},
          {"min_num_cameras", o.min_num_cameras},
          {"max_gps_sigma_deg", o.max_gps_sigma_deg},
          {"gnss_altitude_drift_m", o.gnss_altitude_drift_m},
          {"baro_altitude_drift_m", o.baro_altitude_drift_m},
          {"gnss_vertical_per_horizontal", o.gnss_vertical_per_horizontal},
          {"min_gimbal_fraction", o.min_gimbal_fraction},
          {"gimbal_outlier_deg", o.gimbal_outlier_deg},
          {"gimbal_bias_deg", o.gimbal_bias_deg},
          {"max_gimbal_sigma_deg", o.max_gimbal_sigma_deg},
          {"flight_plane_inlier_fraction", o.flight_plane_inlier_fraction},
          {"min_flight_plane_fraction", o.min_flight_plane_fraction},
          {"max_flight_plane_rms_fraction", o.max_flight_plane_rms_fraction},
          {"flight_altitude_hold_fraction", o.flight_altitude_hold_fraction},
          {"max_flight_plane_sigma_deg", o.max_flight_plane_sigma_deg},
          {"max_flight_plane_ground_angle_deg", o.max_flight_plane_ground_angle_deg},
          {"ground_normal_sigma_deg", o.ground_normal_sigma_deg},
          {"max_disagreement_sigmas", o.max_disagreement_sigmas}};
}

Json JsonFromGravityEstimate(const GravityEstimate& g) {
  return {{"source", g.source},
          {"status", g.success ? "ok" : "unused"},
          {"reason", g.reason},
          {"up_model", {g.up_model.x(), g.up_model.y(), g.up_model.z()}},
          {"sigma_deg", g.sigma_deg},
          {"num_cameras", g.num_cameras},
          {"rms_residual", g.rms_residual}};
}

Json JsonFromLevelingReport(const LevelingReport& r) {
  Json j;
  j["up_source"] = r.up_source;
  j["up_sources"] = r.up_sources;
  j["up_model"] = {r.up_model.x(), r.up_model.y(), r.up_model.z()};
  j["tilt_sigma_deg"] = r.tilt_sigma_deg;
  j["ground_slope_deg"] = r.ground_slope_deg;
  j["ground_downhill_leveled"] = {r.ground_downhill_leveled.x(), r.ground_downhill_leveled.y()};
  Json gravity = Json::object();
  for (size_t i = 0; i < r.cues.size(); ++i) {
    Json g = JsonFromGravityEstimate(r.cues[i]);
    g["used"] =
        std::find(r.up_sources.begin(), r.up_sources.end(), r.cues[i].source) != r.up_sources.end();
    g["angle_from_up_deg"] = r.cue_angle_from_up_deg[i];
    gravity[r.cues[i].source] = g;
  }
  gravity["disagreement_deg"] = r.gravity_disagreement_deg;
  gravity["disagree"] = r.cues_disagree;
  j["gravity"] = gravity;
  j["warnings"] = r.warnings;
  return j;
}

}  // namespace geoalign
