#include "reconstruct/distortion.h"

#include <algorithm>
#include <cmath>
#include <optional>
#include <unordered_map>

#include <Eigen/Eigenvalues>
#include <Eigen/LU>

#include "core/format.h"
#include "core/timer.h"
#include "core/umeyama.h"
#include "reconstruct/focal.h"

namespace geoalign {

namespace fs = std::filesystem;

bool DistortionOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& what) {
    if (error) *error = what;
    return false;
  };
  if (!(std::isfinite(k1_step) && k1_step > 0.0 && k1_step <= 0.2)) {
    return fail("distortion.k1_step must be in (0, 0.2]");
  }
  if (!(std::isfinite(rms_tolerance_fraction) && rms_tolerance_fraction > 0.0 &&
        rms_tolerance_fraction < 1.0)) {
    return fail("distortion.rms_tolerance_fraction must be in (0, 1)");
  }
  if (!(std::isfinite(max_spread_sigma_rel) && max_spread_sigma_rel > 0.0 &&
        max_spread_sigma_rel <= 1.0)) {
    return fail("distortion.max_spread_sigma_rel must be in (0, 1]");
  }
  return true;
}

DistortionWeighing WeighDistortionProfile(const DistortionProfile& p,
                                          const DistortionOptions& options) {
  DistortionWeighing w;
  const double step = std::abs(p.k1_step);
  w.spread_per_k1 = step > 0 ? p.spread_change_rel / p.k1_step : 0.0;
  w.dome_per_k1 = step > 0 ? p.dome_change_per_unit / p.k1_step : 0.0;
  const double rise = p.free_cost_px > 0 ? p.held_cost_px / p.free_cost_px - 1.0 : 0.0;
  // The RMS rises as (1 + c d^2) for a k1 change d; sigma is the change that
  // raises it by the tolerance.
  const double uncapped_sigma = rise > 0 && std::isfinite(rise)
                                    ? step * std::sqrt(options.rms_tolerance_fraction / rise)
                                    : INFINITY;
  const double spread = std::abs(w.spread_per_k1) * uncapped_sigma;
  if (!std::isfinite(uncapped_sigma) || !(spread <= options.max_spread_sigma_rel)) {
    w.capped = true;
    w.camera_spread_sigma_rel = options.max_spread_sigma_rel;
    w.k1_sigma = std::abs(w.spread_per_k1) > 0
                     ? options.max_spread_sigma_rel / std::abs(w.spread_per_k1)
                     : uncapped_sigma;
  } else {
    w.k1_sigma = uncapped_sigma;
    w.camera_spread_sigma_rel = spread;
  }
  return w;
}

namespace {

std::optional<double> Sim3ScaleOf(const std::vector<Eigen::Vector3d>& a,
                                  const std::vector<Eigen::Vector3d>& b) {
  if (a.size() < 3) return std::nullopt;
  const std::optional<Sim3> fit = EstimateSim3Umeyama(a, b, true);
  if (!fit || !(fit->scale > 0)) return std::nullopt;
  return fit->scale;
}

// The index of k1 in the camera's parameters; nullopt for a model without one.
std::optional<size_t> K1Index(const Camera& camera) {
  switch (camera.model) {
    case CameraModelId::kSimpleRadial:
    case CameraModelId::kRadial:
      return 3;
    case CameraModelId::kOpenCV:
      return 4;
    default:
      return std::nullopt;
  }
}

// The points of `a` that `b` has too (by id), in the same order.
void MatchedPoints(const ColmapModel& a, const ColmapModel& b, std::vector<Eigen::Vector3d>* pa,
                   std::vector<Eigen::Vector3d>* pb) {
  std::unordered_map<uint64_t, size_t> b_points;
  b_points.reserve(b.points.size());
  for (size_t i = 0; i < b.points.size(); ++i) b_points.emplace(b.points[i].point3D_id, i);
  pa->reserve(a.points.size());
  pb->reserve(a.points.size());
  for (const ColmapPoint3D& p : a.points) {
    const auto it = b_points.find(p.point3D_id);
    if (it == b_points.end()) continue;
    pa->push_back(p.xyz);
    pb->push_back(b.points[it->second].xyz);
  }
}

// Least squares of z = c0 + c1 x + c2 y + c3 (x^2 + y^2), twice: the second
// time without the residuals beyond 3 robust sigmas of the first. nullopt
// when the design is singular.
std::optional<double> FitDomeTerm(const std::vector<Eigen::Vector3d>& xyz) {
  std::vector<bool> keep(xyz.size(), true);
  std::optional<double> dome;
  for (int pass = 0; pass < 2; ++pass) {
    Eigen::Matrix4d normal = Eigen::Matrix4d::Zero();
    Eigen::Vector4d rhs = Eigen::Vector4d::Zero();
    for (size_t i = 0; i < xyz.size(); ++i) {
      if (!keep[i]) continue;
      const Eigen::Vector4d row(1.0, xyz[i].x(), xyz[i].y(), xyz[i].head<2>().squaredNorm());
      normal += row * row.transpose();
      rhs += row * xyz[i].z();
    }
    const Eigen::FullPivLU<Eigen::Matrix4d> lu(normal);
    if (!lu.isInvertible()) return std::nullopt;
    const Eigen::Vector4d c = lu.solve(rhs);
    dome = c[3];
    std::vector<double> abs_res(xyz.size());
    for (size_t i = 0; i < xyz.size(); ++i) {
      abs_res[i] = std::abs(c[0] + c[1] * xyz[i].x() + c[2] * xyz[i].y() +
                            c[3] * xyz[i].head<2>().squaredNorm() - xyz[i].z());
    }
    std::vector<double> sorted = abs_res;
    std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
    const double limit = 3.0 * 1.4826 * sorted[sorted.size() / 2];
    for (size_t i = 0; i < xyz.size(); ++i) keep[i] = abs_res[i] <= limit;
  }
  return dome;
}

}  // namespace

double SpreadChangeRel(const ColmapModel& a, const ColmapModel& b) {
  std::vector<Eigen::Vector3d> ca, cb, pa, pb;
  const auto b_images = b.ImageIndexById();
  ca.reserve(a.images.size());
  cb.reserve(a.images.size());
  for (const ColmapImage& im : a.images) {
    const auto it = b_images.find(im.image_id);
    if (it == b_images.end()) continue;
    ca.push_back(im.ProjectionCenter());
    cb.push_back(b.images[it->second].ProjectionCenter());
  }
  MatchedPoints(a, b, &pa, &pb);
  const auto sc = Sim3ScaleOf(ca, cb), sp = Sim3ScaleOf(pa, pb);
  if (!sc || !sp) return 0.0;
  return *sc / *sp - 1.0;
}

double DomeChangePerUnit(const ColmapModel& a, const ColmapModel& b) {
  std::vector<Eigen::Vector3d> pa, pb;
  MatchedPoints(a, b, &pa, &pb);
  if (pa.size() < 10 || a.images.empty()) return 0.0;
  // b's points on a's (the similarity out), then the height differences
  // along the normal of a's points (towards its cameras) over the plane.
  const std::optional<Sim3> a_from_b = EstimateSim3Umeyama(pb, pa, true);
  if (!a_from_b) return 0.0;
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  for (const auto& p : pa) center += p;
  center /= static_cast<double>(pa.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto& p : pa) cov += (p - center) * (p - center).transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
  Eigen::Vector3d up = eig.eigenvectors().col(0);
  Eigen::Vector3d cameras = Eigen::Vector3d::Zero();
  for (const ColmapImage& im : a.images) cameras += im.ProjectionCenter();
  cameras /= static_cast<double>(a.images.size());
  if (up.dot(cameras - center) < 0) up = -up;
  const Eigen::Vector3d u = eig.eigenvectors().col(2), v = up.cross(u);
  std::vector<Eigen::Vector3d> xyz;
  xyz.reserve(pa.size());
  for (size_t i = 0; i < pa.size(); ++i) {
    const Eigen::Vector3d x = pa[i] - center;
    xyz.emplace_back(x.dot(u), x.dot(v), (*a_from_b * pb[i] - pa[i]).dot(up));
  }
  return FitDomeTerm(xyz).value_or(0.0);
}

Json JsonFromDistortionReport(const DistortionReport& r) {
  Json j;
  j["status"] = r.status;
  j["reason"] = r.reason;
  if (r.status == "measured") {
    const DistortionProfile& p = r.profile;
    const DistortionWeighing& w = r.weighing;
    j["k1"] = p.k1;
    j["k1_step"] = p.k1_step;
    j["free_cost_px"] = p.free_cost_px;
    j["held_cost_px"] = p.held_cost_px;
    j["num_residuals"] = p.num_residuals;
    j["spread_change_rel"] = p.spread_change_rel;
    j["dome_change_per_unit"] = p.dome_change_per_unit;
    j["k1_sigma"] = std::isfinite(w.k1_sigma) ? Json(w.k1_sigma) : Json(nullptr);
    j["spread_per_k1"] = w.spread_per_k1;
    j["camera_spread_sigma_rel"] = w.camera_spread_sigma_rel;
    j["dome_per_k1"] = w.dome_per_k1;
    j["capped"] = w.capped;
  }
  j["time_s"] = r.time_s;
  return j;
}

DistortionReport ProfileModelDistortion(const std::string& colmap, const DistortionOptions& options,
                                        bool focal_held, const fs::path& work_dir,
                                        const fs::path& log_dir, const ColmapModel& model,
                                        std::vector<ColmapStageReport>* stages,
                                        const std::optional<BundleAdjusterSummary>& at_minimum) {
  const Stopwatch watch;
  DistortionReport report;
  if (model.cameras.size() != 1) {
    report.reason = std::to_string(model.cameras.size()) + " cameras (one is profiled)";
    return report;
  }
  const std::optional<size_t> k1_index = K1Index(model.cameras[0]);
  if (!k1_index) {
    report.reason =
        "the camera model " + CameraModelName(model.cameras[0].model) + " has no radial term";
    return report;
  }
  fs::create_directories(work_dir);
  // The baseline at the model's own minimum (the same parameters free), then
  // k1 held a step away, in the direction away from zero.
  const BundleAdjusted free =
      at_minimum && at_minimum->final_cost_px > 0 && at_minimum->num_residuals > 0
          ? BundleAdjusted{model, *at_minimum}
          : RunBundleAdjuster(colmap, model, !focal_held, true, work_dir, "distortion_free",
                              log_dir, stages);
  DistortionProfile& p = report.profile;
  p.k1 = free.model.cameras[0].params.at(*k1_index);
  p.k1_step = p.k1 < 0 ? -options.k1_step : options.k1_step;
  ColmapModel stepped = free.model;
  stepped.cameras[0].params[*k1_index] = p.k1 + p.k1_step;
  const BundleAdjusted held = RunBundleAdjuster(colmap, stepped, !focal_held, false, work_dir,
                                                "distortion_held", log_dir, stages);
  p.free_cost_px = free.summary.final_cost_px;
  p.held_cost_px = held.summary.final_cost_px;
  p.num_residuals = free.summary.num_residuals;
  p.spread_change_rel = SpreadChangeRel(free.model, held.model);
  // In the input model's units (the adjustment may rescale it a little).
  std::vector<Eigen::Vector3d> pf, pm;
  MatchedPoints(free.model, model, &pf, &pm);
  const std::optional<double> model_per_free = Sim3ScaleOf(pf, pm);
  p.dome_change_per_unit =
      model_per_free ? DomeChangePerUnit(free.model, held.model) / *model_per_free : 0.0;
  report.weighing = WeighDistortionProfile(p, options);
  report.status = "measured";
  report.reason = "k1 " + FormatFixed(p.k1, 4) + " +- " + FormatFixed(report.weighing.k1_sigma, 4) +
                  ": the cameras' spread over the ground's is known to " +
                  FormatFixed(100.0 * report.weighing.camera_spread_sigma_rel, 2) + "%" +
                  (report.weighing.capped ? " (capped: the flight does not fix k1)" : "");
  std::error_code ec;
  fs::remove_all(work_dir, ec);
  report.time_s = watch.Seconds();
  return report;
}

}  // namespace geoalign
