#include "georef/dem_tilt.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <ceres/ceres.h>

namespace geoalign {

namespace {

double DegFromRadian(double r) { return r * 180.0 / M_PI; }

struct PlaneResidual {
  PlaneResidual(double e, double n, double d) : e_(e), n_(n), d_(d) {}
  template <typename T>
  bool operator()(const T* const p, T* residual) const {
    residual[0] = p[0] * e_ + p[1] * n_ + p[2] - d_;
    return true;
  }

 private:
  double e_, n_, d_;
};

// A few parameters over many residuals, silently; false when unusable.
bool SolveSmall(ceres::Problem* problem) {
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::DENSE_QR;
  so.max_num_iterations = 50;
  so.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(so, problem, &summary);
  return summary.IsSolutionUsable();
}

// The plane with the dome term: p = [slope e, slope n, offset, dome].
struct DomeResidual {
  DomeResidual(double e, double n, double d) : e_(e), n_(n), d_(d) {}
  template <typename T>
  bool operator()(const T* const p, T* residual) const {
    residual[0] = p[0] * e_ + p[1] * n_ + p[2] + p[3] * (e_ * e_ + n_ * n_) - d_;
    return true;
  }

 private:
  double e_, n_, d_;
};

double Median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

// The dome's fit from the plane's solution `plane` (Huber, as the plane),
// its sigma from the fit's normal equations with the plane's scatter and
// independent samples, and the DEM's systematic error shaped as a dome: an
// RMS of dem_systematic_sigma_m over the points is a curvature of that over
// the RMS of |x|^2 about its mean.
void FitDome(const std::vector<GroundHeightDifference>& d, const Eigen::Vector2d& mean,
             const double plane[3], double residual_sigma_m, double n_eff,
             const DemTiltOptions& options, DemTiltReport* r) {
  double p[4] = {plane[0], plane[1], plane[2], 0.0};
  ceres::Problem problem;
  double mean_r2 = 0;
  for (const auto& g : d) {
    const Eigen::Vector2d x = g.east_north - mean;
    mean_r2 += x.squaredNorm();
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<DomeResidual, 1, 4>(
                                 new DomeResidual(x.x(), x.y(), g.model_minus_dem_m)),
                             new ceres::HuberLoss(options.huber_m), p);
  }
  mean_r2 /= static_cast<double>(d.size());
  if (!SolveSmall(&problem)) return;
  Eigen::Matrix4d normal = Eigen::Matrix4d::Zero();
  double r2_var = 0;
  for (const auto& g : d) {
    const Eigen::Vector2d x = g.east_north - mean;
    const double r2 = x.squaredNorm();
    const double res = p[0] * x.x() + p[1] * x.y() + p[2] + p[3] * r2 - g.model_minus_dem_m;
    const double w = std::abs(res) <= options.huber_m ? 1.0 : options.huber_m / std::abs(res);
    const Eigen::Vector4d row(x.x(), x.y(), 1.0, r2);
    normal += w * row * row.transpose();
    r2_var += (r2 - mean_r2) * (r2 - mean_r2);
  }
  const double r2_rms = std::sqrt(r2_var / static_cast<double>(d.size()));
  const Eigen::Matrix4d cov = residual_sigma_m * residual_sigma_m * normal.inverse() *
                              (static_cast<double>(d.size()) / n_eff);
  if (!(r2_rms > 0) || !cov.allFinite() || !(cov(3, 3) >= 0)) return;
  r->dome_per_m = p[3];
  r->dome_sigma_per_m = std::hypot(std::sqrt(cov(3, 3)), options.dem_systematic_sigma_m / r2_rms);
}

}  // namespace

bool DemTiltOptions::IsValid(std::string* error) const {
  if (!(dem_systematic_sigma_m >= 0)) return *error = "dem_systematic_sigma_m must be >= 0", false;
  if (!(model_shape_sigma_deg >= 0 && model_shape_sigma_deg < 45)) {
    return *error = "model_shape_sigma_deg must be in [0, 45)", false;
  }
  if (!(huber_m > 0)) return *error = "huber_m must be > 0", false;
  if (min_points < 3 || max_points < min_points) {
    return *error = "need 3 <= min_points <= max_points", false;
  }
  if (max_independent_samples < 3) return *error = "max_independent_samples must be >= 3", false;
  return true;
}

DemTiltReport FitDemTilt(const std::vector<GroundHeightDifference>& differences,
                         std::optional<double> level_sigma_deg, const DemTiltOptions& options) {
  DemTiltReport r;
  std::string error;
  if (!options.IsValid(&error)) return r.status = "failed", r.reason = error, r;
  if (!options.enabled) return r.reason = "switched off", r;
  // An even subsample when there are more points than needed.
  const size_t step = std::max<size_t>(1, differences.size() / options.max_points);
  std::vector<GroundHeightDifference> d;
  d.reserve(differences.size() / step + 1);
  for (size_t i = 0; i < differences.size(); i += step) d.push_back(differences[i]);
  r.num_points = static_cast<int>(d.size());
  if (r.num_points < options.min_points) {
    r.reason = "only " + std::to_string(r.num_points) + " ground points on the DEM";
    return r;
  }
  // Centred coordinates keep the offset and slopes uncorrelated.
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (const auto& g : d) mean += g.east_north;
  mean /= static_cast<double>(d.size());
  std::vector<double> diffs;
  diffs.reserve(d.size());
  for (const auto& g : d) diffs.push_back(g.model_minus_dem_m);
  double p[3] = {0.0, 0.0, Median(diffs)};
  ceres::Problem problem;
  for (const auto& g : d) {
    const Eigen::Vector2d x = g.east_north - mean;
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<PlaneResidual, 1, 3>(
                                 new PlaneResidual(x.x(), x.y(), g.model_minus_dem_m)),
                             new ceres::HuberLoss(options.huber_m), p);
  }
  if (!SolveSmall(&problem)) {
    r.status = "failed";
    r.reason = "the plane fit did not converge";
    return r;
  }
  // Robust scatter and the slope covariance of the (inlier-weighted) design.
  std::vector<double> abs_res;
  abs_res.reserve(d.size());
  Eigen::Matrix3d normal = Eigen::Matrix3d::Zero();
  Eigen::Matrix2d spread = Eigen::Matrix2d::Zero();
  for (const auto& g : d) {
    const Eigen::Vector2d x = g.east_north - mean;
    const double res = p[0] * x.x() + p[1] * x.y() + p[2] - g.model_minus_dem_m;
    abs_res.push_back(std::abs(res));
    const double w = std::abs(res) <= options.huber_m ? 1.0 : options.huber_m / std::abs(res);
    const Eigen::Vector3d row(x.x(), x.y(), 1.0);
    normal += w * row * row.transpose();
    spread += x * x.transpose();
  }
  r.residual_sigma_m = std::max(1e-3, 1.4826 * Median(abs_res));
  const double n_eff = std::min<double>(r.num_points, options.max_independent_samples);
  const Eigen::Matrix3d cov =
      r.residual_sigma_m * r.residual_sigma_m * normal.inverse() * (r.num_points / n_eff);
  const double weakest_sigma_m = std::sqrt(std::max(
      0.0, Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(spread / r.num_points).eigenvalues()(0)));
  if (!(weakest_sigma_m > 0) || !cov.allFinite()) {
    r.status = "failed";
    r.reason = "the ground points are collinear";
    return r;
  }
  // Per-axis slope sigma: the fit's, and the DEM's own tilt across the width.
  const double fit_slope = std::sqrt(0.5 * (cov(0, 0) + cov(1, 1)));
  const double systematic =
      options.dem_systematic_sigma_m / (2.0 * std::sqrt(3.0) * weakest_sigma_m);
  r.slope_en = Eigen::Vector2d(p[0], p[1]);
  r.offset_m = p[2] - r.slope_en.dot(mean);
  r.tilt_deg = DegFromRadian(std::atan(r.slope_en.norm()));
  r.sigma_deg = std::hypot(DegFromRadian(std::atan(std::hypot(fit_slope, systematic))),
                           options.model_shape_sigma_deg);
  // Against the levelling's own sigma (the ground normal's when unknown).
  const double level = level_sigma_deg.value_or(2.5);
  const double vl = level * level, vd = r.sigma_deg * r.sigma_deg;
  r.weight = vl / (vl + vd);
  r.combined_sigma_deg = std::sqrt(vl * vd / (vl + vd));
  r.disagrees = r.tilt_deg > 3.0 * std::sqrt(vl + vd);
  r.correction_deg = DegFromRadian(std::atan(r.weight * r.slope_en.norm()));
  FitDome(d, mean, p, r.residual_sigma_m, n_eff, options, &r);
  r.status = "ok";
  return r;
}

Sim3 LeveledCorrectionFor(const Eigen::Vector2d& slope_leveled,
                          const Eigen::Vector2d& center_leveled) {
  const Eigen::Vector3d up_true =
      Eigen::Vector3d(-slope_leveled.x(), -slope_leveled.y(), 1.0).normalized();
  const Eigen::Quaterniond r =
      Eigen::Quaterniond::FromTwoVectors(up_true, Eigen::Vector3d::UnitZ());
  const Eigen::Vector3d c(center_leveled.x(), center_leveled.y(), 0.0);
  return Sim3(1.0, r, c - r * c);
}

Json JsonFromDemTiltReport(const DemTiltReport& r) {
  return {{"status", r.status},         {"reason", r.reason},
          {"num_points", r.num_points}, {"slope_east_north", {r.slope_en.x(), r.slope_en.y()}},
          {"offset_m", r.offset_m},     {"residual_sigma_m", r.residual_sigma_m},
          {"tilt_deg", r.tilt_deg},     {"sigma_deg", r.sigma_deg},
          {"weight", r.weight},         {"combined_sigma_deg", r.combined_sigma_deg},
          {"disagrees", r.disagrees},   {"correction_deg", r.correction_deg},
          {"dome_per_m", r.dome_per_m}, {"dome_sigma_per_m", r.dome_sigma_per_m}};
}

}  // namespace geoalign
