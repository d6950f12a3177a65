#include "locate/track_smoothing.h"

#include <algorithm>
#include <cmath>
#include <memory>

#include <ceres/ceres.h>

#include "georef/geodesy.h"

namespace geoalign {

namespace {

// (p - fix) / sigma.
struct FixResidual {
  FixResidual(const Eigen::Vector2d& fix, double sigma) : fix_(fix), sigma_(sigma) {}
  template <typename T>
  bool operator()(const T* p, T* r) const {
    r[0] = (p[0] - T(fix_.x())) / T(sigma_);
    r[1] = (p[1] - T(fix_.y())) / T(sigma_);
    return true;
  }
  Eigen::Vector2d fix_;
  double sigma_;
};

// The change of velocity between (a, b) and (b, c), over the mean interval.
struct ConstantVelocityResidual {
  ConstantVelocityResidual(double dt_ab, double dt_bc, double accel_sigma)
      : dt_ab_(dt_ab), dt_bc_(dt_bc), scale_(1.0 / (accel_sigma * 0.5 * (dt_ab + dt_bc))) {}
  template <typename T>
  bool operator()(const T* a, const T* b, const T* c, T* r) const {
    for (int k = 0; k < 2; ++k)
      r[k] = ((c[k] - b[k]) / T(dt_bc_) - (b[k] - a[k]) / T(dt_ab_)) * T(scale_);
    return true;
  }
  double dt_ab_, dt_bc_, scale_;
};

}  // namespace

TrackSmoothingReport SmoothTrack(const TrackSmoothingOptions& options, LocateReport* report) {
  TrackSmoothingReport out;
  std::vector<size_t> used;  // photos in capture order (the report's order)
  for (size_t i = 0; i < report->photos.size(); ++i) {
    const LocatedPhoto& p = report->photos[i];
    if (p.ok() && p.capture_time_s) used.push_back(i);
  }
  if (!options.enabled || static_cast<int>(used.size()) < options.min_fixes) return out;
  std::stable_sort(used.begin(), used.end(), [&](size_t a, size_t b) {
    return *report->photos[a].capture_time_s < *report->photos[b].capture_time_s;
  });
  const LatLon o{report->photos[used[0]].lat, report->photos[used[0]].lon};
  const LocalEnu enu(o.lat, o.lon, 0.0);
  std::vector<Eigen::Vector2d> fixes, positions;
  for (size_t i : used) {
    const LocatedPhoto& p = report->photos[i];
    fixes.push_back(enu.EnuFromWgs84(p.lat, p.lon, 0.0).head<2>());
  }
  positions = fixes;
  ceres::Problem problem;
  for (size_t k = 0; k < used.size(); ++k) {
    const double sigma = std::max(0.1, report->photos[used[k]].sigma_m);
    problem.AddResidualBlock(
        new ceres::AutoDiffCostFunction<FixResidual, 2, 2>(new FixResidual(fixes[k], sigma)),
        new ceres::HuberLoss(1.0), positions[k].data());
  }
  for (size_t k = 1; k + 1 < used.size(); ++k) {
    const double t0 = *report->photos[used[k - 1]].capture_time_s;
    const double t1 = *report->photos[used[k]].capture_time_s;
    const double t2 = *report->photos[used[k + 1]].capture_time_s;
    const double dt_ab = std::max(0.1, t1 - t0), dt_bc = std::max(0.1, t2 - t1);
    problem.AddResidualBlock(
        new ceres::AutoDiffCostFunction<ConstantVelocityResidual, 2, 2, 2, 2>(
            new ConstantVelocityResidual(dt_ab, dt_bc, options.accel_sigma_m_s2)),
        nullptr, positions[k - 1].data(), positions[k].data(), positions[k + 1].data());
  }
  ceres::Solver::Options solver;
  solver.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
  solver.max_num_iterations = 100;
  solver.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(solver, &problem, &summary);
  out.num_checked = static_cast<int>(used.size());
  for (size_t k = 0; k < used.size(); ++k) {
    LocatedPhoto& p = report->photos[used[k]];
    const double d = (positions[k] - fixes[k]).norm();
    p.track_residual_m = d;
    const double limit = std::max(options.flag_sigmas * p.sigma_m, options.flag_min_m);
    if (d <= limit) continue;
    p.status = "rejected";
    p.reason = "inconsistent with its neighbours in the track: " + std::to_string(d) +
               " m from the smoothed track (limit " + std::to_string(limit) + " m)";
    ++out.num_flagged;
  }
  report->num_ok -= out.num_flagged;
  report->num_rejected += out.num_flagged;
  return out;
}

}  // namespace geoalign
