#include "reconstruct/distortion.h"

#include <algorithm>
#include <cmath>
#include <optional>
#include <unordered_map>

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
  std::unordered_map<uint64_t, size_t> b_points;
  b_points.reserve(b.points.size());
  for (size_t i = 0; i < b.points.size(); ++i) b_points.emplace(b.points[i].point3D_id, i);
  pa.reserve(a.points.size());
  pb.reserve(a.points.size());
  for (const ColmapPoint3D& p : a.points) {
    const auto it = b_points.find(p.point3D_id);
    if (it == b_points.end()) continue;
    pa.push_back(p.xyz);
    pb.push_back(b.points[it->second].xyz);
  }
  const auto sc = Sim3ScaleOf(ca, cb), sp = Sim3ScaleOf(pa, pb);
  if (!sc || !sp) return 0.0;
  return *sc / *sp - 1.0;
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
    j["k1_sigma"] = std::isfinite(w.k1_sigma) ? Json(w.k1_sigma) : Json(nullptr);
    j["spread_per_k1"] = w.spread_per_k1;
    j["camera_spread_sigma_rel"] = w.camera_spread_sigma_rel;
    j["capped"] = w.capped;
  }
  j["time_s"] = r.time_s;
  return j;
}

DistortionReport ProfileModelDistortion(const std::string& colmap, const DistortionOptions& options,
                                        bool focal_held, const fs::path& work_dir,
                                        const fs::path& log_dir, const ColmapModel& model,
                                        std::vector<ColmapStageReport>* stages) {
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
  const BundleAdjusted free = RunBundleAdjuster(colmap, model, !focal_held, true, work_dir,
                                                "distortion_free", log_dir, stages);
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
