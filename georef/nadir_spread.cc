#include "georef/nadir_spread.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Dense>
#include <Eigen/Geometry>

namespace geoalign {

namespace {

constexpr double kDegPerRad = 180.0 / M_PI;

struct Lean {
  Eigen::Vector2d xy;     // levelled XY of the centre
  double height = 0;      // above the ground
  Eigen::Vector2d tan;    // tan of the lean, per levelled axis
  Eigen::Vector2d right;  // the image-right axis, horizontal, unit
};

struct LeanFit {
  bool ok = false;
  Eigen::VectorXd x;        // t0 (2), d, [camera-frame lean (2)]
  double sigma = 0;         // per axis, of the residuals (unfloored)
  double d_sigma_unit = 0;  // d's sigma for a unit lean sigma
  Eigen::Vector2d center = Eigen::Vector2d::Zero();
  std::vector<double> residual;  // per photo, the residual lean's norm
};

// a_i = t0 - d (xy_i - c) / h_i [+ b_x right_i + b_y perp(right_i)], least squares.
LeanFit FitLeans(const std::vector<Lean>& leans, bool camera_frame) {
  LeanFit f;
  const Eigen::Index n = static_cast<Eigen::Index>(leans.size());
  const Eigen::Index k = camera_frame ? 5 : 3;
  if (2 * n <= k) return f;
  for (const Lean& l : leans) f.center += l.xy;
  f.center /= static_cast<double>(n);
  Eigen::MatrixXd a = Eigen::MatrixXd::Zero(2 * n, k);
  Eigen::VectorXd y(2 * n);
  for (Eigen::Index i = 0; i < n; ++i) {
    const Lean& l = leans[static_cast<size_t>(i)];
    const Eigen::Vector2d p = (l.xy - f.center) / l.height;
    const Eigen::Vector2d perp(-l.right.y(), l.right.x());
    for (Eigen::Index axis = 0; axis < 2; ++axis) {
      const Eigen::Index row = 2 * i + axis;
      a(row, axis) = 1.0;
      a(row, 2) = -p[axis];
      if (camera_frame) {
        a(row, 3) = l.right[axis];
        a(row, 4) = perp[axis];
      }
      y[row] = l.tan[axis];
    }
  }
  const Eigen::MatrixXd normal = a.transpose() * a;
  const Eigen::LDLT<Eigen::MatrixXd> ldlt(normal);
  if (ldlt.info() != Eigen::Success) return f;
  f.x = ldlt.solve(a.transpose() * y);
  const Eigen::VectorXd r = y - a * f.x;
  f.sigma = std::sqrt(r.squaredNorm() / static_cast<double>(2 * n - k));
  const Eigen::MatrixXd inv = ldlt.solve(Eigen::MatrixXd::Identity(k, k));
  f.d_sigma_unit = std::sqrt(std::max(0.0, inv(2, 2)));
  f.residual.resize(static_cast<size_t>(n));
  for (Eigen::Index i = 0; i < n; ++i)
    f.residual[static_cast<size_t>(i)] = r.segment<2>(2 * i).norm();
  f.ok = f.x.allFinite() && std::isfinite(f.sigma) && std::isfinite(f.d_sigma_unit) &&
         f.d_sigma_unit > 0;
  return f;
}

// The photo's lean (tan, per levelled axis) from where it should have looked:
// nadir, or the gimbal's record: the camera turned by the least rotation that
// puts gravity's up where the gimbal saw it.
Eigen::Vector2d LeanOf(const LeaningCamera& c, bool gimbal) {
  const Eigen::Matrix3d& world_from_cam = c.leveled_from_camera;
  const Eigen::Vector3d axis = world_from_cam.col(2);
  Eigen::Vector2d lean = axis.head<2>() / -axis.z();
  if (!gimbal) return lean;
  const Eigen::Vector3d up_model = world_from_cam.transpose() * Eigen::Vector3d::UnitZ();
  const Eigen::Quaterniond turn =
      Eigen::Quaterniond::FromTwoVectors(c.gimbal_up_in_camera->normalized(), up_model);
  const Eigen::Vector3d expected = world_from_cam * (turn * Eigen::Vector3d::UnitZ());
  return lean - expected.head<2>() / -expected.z();
}

double Median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

}  // namespace

bool NadirSpreadOptions::IsValid(std::string* error) const {
  auto fail = [&](const char* m) {
    if (error) *error = m;
    return false;
  };
  if (!(max_off_nadir_deg > 0 && max_off_nadir_deg < 45))
    return fail("max_off_nadir_deg must be in (0, 45)");
  if (min_cameras < 4) return fail("min_cameras must be at least 4");
  if (!(min_lean_sigma_deg > 0 && min_lean_sigma_deg < 10))
    return fail("min_lean_sigma_deg must be in (0, 10)");
  if (!(outlier_sigmas >= 2)) return fail("outlier_sigmas must be at least 2");
  if (!(min_heading_spread >= 0 && min_heading_spread <= 1))
    return fail("min_heading_spread must be in [0, 1]");
  return true;
}

NadirSpreadReport MeasureSpreadFromLeans(const std::vector<LeaningCamera>& cameras,
                                         double ground_height_leveled,
                                         const NadirSpreadOptions& options) {
  NadirSpreadReport r;
  r.num_cameras = static_cast<int>(cameras.size());
  if (!options.enabled) {
    r.reason = "disabled";
    return r;
  }
  std::vector<Lean> leans;
  std::vector<double> off_nadir;
  leans.reserve(cameras.size());
  off_nadir.reserve(cameras.size());
  const double cos_max = std::cos(options.max_off_nadir_deg / kDegPerRad);
  Eigen::Vector2d right_sum = Eigen::Vector2d::Zero();
  bool gimbal = true;
  for (const LeaningCamera& c : cameras) gimbal = gimbal && c.gimbal_up_in_camera.has_value();
  for (const LeaningCamera& c : cameras) {
    const Eigen::Vector3d axis = c.leveled_from_camera.col(2);
    if (!c.leveled_from_camera.allFinite()) continue;
    off_nadir.push_back(std::acos(std::clamp(-axis.z(), -1.0, 1.0)) * kDegPerRad);
    const double height = c.center_leveled.z() - ground_height_leveled;
    const Eigen::Vector2d right = c.leveled_from_camera.col(0).head<2>();
    if (-axis.z() < cos_max || !(height > 0) || !(right.norm() > 0.5)) continue;
    Lean l;
    l.xy = c.center_leveled.head<2>();
    l.height = height;
    l.tan = LeanOf(c, gimbal);
    l.right = right.normalized();
    right_sum += l.right;
    leans.push_back(l);
  }
  r.median_off_nadir_deg = Median(off_nadir);
  r.reference = gimbal && !cameras.empty() ? "gimbal" : "nadir";
  r.num_nadir = static_cast<int>(leans.size());
  if (r.num_nadir < options.min_cameras) {
    r.reason = std::to_string(r.num_nadir) + " photo(s) within " +
               std::to_string(static_cast<int>(options.max_off_nadir_deg)) +
               " degrees of nadir, fewer than " + std::to_string(options.min_cameras);
    return r;
  }
  r.camera_frame_lean = 1.0 - right_sum.norm() / r.num_nadir >= options.min_heading_spread;
  const double floor = options.min_lean_sigma_deg / kDegPerRad;
  LeanFit fit;
  for (int round = 0; round < 3; ++round) {
    fit = FitLeans(leans, r.camera_frame_lean);
    if (!fit.ok) break;
    const double cut = options.outlier_sigmas * std::max(fit.sigma, floor) * std::sqrt(2.0);
    std::vector<Lean> kept;
    kept.reserve(leans.size());
    for (size_t i = 0; i < leans.size(); ++i) {
      if (fit.residual[i] <= cut) kept.push_back(leans[i]);
    }
    if (kept.size() == leans.size() || static_cast<int>(kept.size()) < options.min_cameras) break;
    leans = std::move(kept);
  }
  if (!fit.ok) {
    r.reason = "the photos' positions do not constrain a spread (a degenerate fit)";
    return r;
  }
  r.num_used = static_cast<int>(leans.size());
  r.center_leveled = fit.center;
  const double sigma = std::max(fit.sigma, floor);
  r.lean_sigma_deg = sigma * kDegPerRad;
  // The fit's x[2] is the share of a photo's offset from the centre it sits
  // off: P - P' = -x (P' - c); the spread d with P' - c = (1 + d)(P - c) is
  // x / (1 - x).
  const double x = fit.x[2];
  if (!(std::abs(x) < 0.5)) {
    r.reason = "the leans put the cameras' spread off by more than half: not nadir photos";
    return r;
  }
  r.spread_rel = x / (1.0 - x);
  r.spread_sigma_rel = sigma * fit.d_sigma_unit / ((1.0 - x) * (1.0 - x));
  r.status = "ok";
  return r;
}

Json JsonFromNadirSpreadReport(const NadirSpreadReport& r) {
  return {{"status", r.status},
          {"reason", r.reason},
          {"num_cameras", r.num_cameras},
          {"num_nadir", r.num_nadir},
          {"num_used", r.num_used},
          {"median_off_nadir_deg", r.median_off_nadir_deg},
          {"reference", r.reference},
          {"camera_frame_lean", r.camera_frame_lean},
          {"lean_sigma_deg", r.lean_sigma_deg},
          {"spread_rel", r.spread_rel},
          {"spread_sigma_rel", r.spread_sigma_rel},
          {"center_leveled", {r.center_leveled.x(), r.center_leveled.y()}}};
}

NadirSpreadReport NadirSpreadReportFromJson(const Json& j) {
  NadirSpreadReport r;
  auto number = [&](const char* key, double fallback) {
    return j.contains(key) && j[key].is_number() ? j[key].get<double>() : fallback;
  };
  auto text = [&](const char* key) {
    return j.contains(key) && j[key].is_string() ? j[key].get<std::string>() : std::string();
  };
  r.status = text("status");
  if (r.status.empty()) r.status = "unused";
  r.reason = text("reason");
  r.reference = text("reference");
  if (r.reference.empty()) r.reference = "nadir";
  r.num_cameras = static_cast<int>(number("num_cameras", 0));
  r.num_nadir = static_cast<int>(number("num_nadir", 0));
  r.num_used = static_cast<int>(number("num_used", 0));
  r.median_off_nadir_deg = number("median_off_nadir_deg", 0);
  r.camera_frame_lean = j.contains("camera_frame_lean") && j["camera_frame_lean"].is_boolean() &&
                        j["camera_frame_lean"].get<bool>();
  r.lean_sigma_deg = number("lean_sigma_deg", 0);
  r.spread_rel = number("spread_rel", 0);
  r.spread_sigma_rel = number("spread_sigma_rel", 0);
  if (j.contains("center_leveled") && j["center_leveled"].is_array() &&
      j["center_leveled"].size() == 2 && j["center_leveled"][0].is_number() &&
      j["center_leveled"][1].is_number()) {
    r.center_leveled =
        Eigen::Vector2d(j["center_leveled"][0].get<double>(), j["center_leveled"][1].get<double>());
  }
  return r;
}

}  // namespace geoalign
