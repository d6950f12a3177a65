#include "reconstruct/gravity.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <Eigen/Eigenvalues>

#include "core/estimators.h"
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
  if (!(gps_inlier_threshold_m > 0))
    return *error = "gravity gps_inlier_threshold_m must be > 0", false;
  if (min_num_cameras < 4) return *error = "gravity min_num_cameras must be >= 4", false;
  if (!(max_gps_sigma_deg > 0)) return *error = "gravity max_gps_sigma_deg must be > 0", false;
  if (!(min_gimbal_fraction > 0 && min_gimbal_fraction <= 1)) {
    return *error = "gravity min_gimbal_fraction must be in (0, 1]", false;
  }
  if (!(gimbal_outlier_deg > 0)) return *error = "gravity gimbal_outlier_deg must be > 0", false;
  if (!(max_gimbal_sigma_deg > 0))
    return *error = "gravity max_gimbal_sigma_deg must be > 0", false;
  if (!(max_disagreement_deg > 0))
    return *error = "gravity max_disagreement_deg must be > 0", false;
  return true;
}

Eigen::Vector3d DownInCameraFromGimbal(double pitch_deg, double roll_deg) {
  // Gimbal frame (x forward, y right, z down), R_ned_from_gimbal =
  // Rz(yaw) Ry(pitch) Rx(roll); gravity (0, 0, 1) in NED is, in the gimbal
  // frame, Rx(-roll) Ry(-pitch) (0, 0, 1) = (-sin p, cos p sin r, cos p cos r).
  // COLMAP's camera axes are (gimbal y, gimbal z, gimbal x).
  const double p = RadFromDeg(pitch_deg), r = RadFromDeg(roll_deg);
  return Eigen::Vector3d(std::cos(p) * std::sin(r), std::cos(p) * std::cos(r), -std::sin(p));
}

namespace {
double AngleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return DegFromRad(std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)));
}
}  // namespace

GravityEstimate GravityFromGps(const std::vector<Eigen::Vector3d>& model_centers,
                               const std::vector<Eigen::Vector3d>& lat_lon_alt,
                               const GravityOptions& options) {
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
  const auto fit = Ransac<Sim3Estimator>(ransac, src, enu);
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
  // a narrow or collinear flight cannot say where up is).
  Eigen::Vector2d mean_xy = Eigen::Vector2d::Zero();
  for (const auto& e : in_enu) mean_xy += e.head<2>();
  mean_xy /= m;
  Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
  double ss_z = 0.0;
  for (int i = 0; i < m; ++i) {
    const Eigen::Vector2d d = in_enu[i].head<2>() - mean_xy;
    cov += d * d.transpose();
    const double rz = (enu_from_model * in_src[i] - in_enu[i]).z();
    ss_z += rz * rz;
  }
  // 7 parameters of a Sim3 over 3m coordinates; the heights carry ~ 3 of them.
  g.rms_residual = std::sqrt(ss_z / std::max(1, m - 3));
  const double lambda_min = Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(cov).eigenvalues()(0);
  if (!(lambda_min > 0)) {
    g.reason = "GPS positions are collinear";
    g.sigma_deg = 90.0;
    return g;
  }
  g.sigma_deg = DegFromRad(std::atan(g.rms_residual / std::sqrt(lambda_min)));
  g.up_model = (enu_from_model.rotation.conjugate() * Eigen::Vector3d::UnitZ()).normalized();
  if (g.sigma_deg > options.max_gps_sigma_deg) {
    g.reason = "the GPS vertical is uncertain to " + std::to_string(g.sigma_deg) +
               " deg (heights scatter by " + std::to_string(g.rms_residual) +
               " m over a spread of " + std::to_string(std::sqrt(lambda_min / m)) + " m)";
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
              DownInCameraFromGimbal(observations[i].pitch_deg, observations[i].roll_deg);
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
  g.sigma_deg = g.rms_residual / std::sqrt(static_cast<double>(g.num_cameras));
  g.up_model = -kept;
  if (g.sigma_deg > options.max_gimbal_sigma_deg) {
    g.reason = "the gimbal's gravity is uncertain to " + std::to_string(g.sigma_deg) + " deg";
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

LevelingReport ChooseLeveling(const GroundPlaneReport& ground,
                              const std::vector<Eigen::Vector3d>& ground_inlier_points,
                              const GravityEstimate& gps, const GravityEstimate& gimbal,
                              LevelUp mode, const GravityOptions& options) {
  LevelingReport r;
  r.gps = gps;
  r.gimbal = gimbal;
  if (!ground.success || ground_inlier_points.empty()) {
    r.reason = "no ground plane";
    return r;
  }
  const Eigen::Vector3d normal = ground.plane.head<3>().normalized();  // towards the cameras
  if (gps.success && gimbal.success) {
    r.gravity_disagreement_deg = AngleDeg(gps.up_model, gimbal.up_model);
    if (r.gravity_disagreement_deg > options.max_disagreement_deg) {
      r.warnings.push_back("the GPS vertical and the gimbal's gravity disagree by " +
                           std::to_string(r.gravity_disagreement_deg) + " deg");
    }
  }
  r.up_source = "ground_normal";
  r.up_model = normal;
  if (mode == LevelUp::kAuto) {
    for (const GravityEstimate* g : {&gps, &gimbal}) {
      if (!g->success) continue;
      if (g->up_model.dot(normal) <= 0.5) {  // > 60 deg: not the ground under a flight
        r.warnings.push_back(g->source + " is " + std::to_string(AngleDeg(g->up_model, normal)) +
                             " deg from the ground normal; not used");
        continue;
      }
      r.up_source = g->source;
      r.up_model = g->up_model;
      break;
    }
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
  j["up_model"] = {r.up_model.x(), r.up_model.y(), r.up_model.z()};
  j["ground_slope_deg"] = r.ground_slope_deg;
  j["ground_downhill_leveled"] = {r.ground_downhill_leveled.x(), r.ground_downhill_leveled.y()};
  j["gravity"] = {{"gps_vertical", JsonFromGravityEstimate(r.gps)},
                  {"gimbal", JsonFromGravityEstimate(r.gimbal)},
                  {"disagreement_deg", r.gravity_disagreement_deg}};
  j["warnings"] = r.warnings;
  return j;
}

}  // namespace geoalign
