#include "reconstruct/focal.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <regex>

#include "core/error.h"
#include "core/file_util.h"
#include "core/format.h"
#include "core/timer.h"
#include "reconstruct/exif.h"

namespace geoalign {

namespace fs = std::filesystem;

bool FocalOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& what) {
    if (error) *error = what;
    return false;
  };
  auto fraction = [](double v) { return std::isfinite(v) && v > 0.0 && v < 1.0; };
  if (!fraction(convention_sigma_fraction)) {
    return fail("focal.convention_sigma_fraction must be in (0, 1)");
  }
  if (!fraction(focal_plane_sigma_fraction)) {
    return fail("focal.focal_plane_sigma_fraction must be in (0, 1)");
  }
  if (!fraction(rms_tolerance_fraction)) {
    return fail("focal.rms_tolerance_fraction must be in (0, 1)");
  }
  if (!std::isfinite(min_change_fraction) || min_change_fraction < 0.0 ||
      min_change_fraction >= 1.0) {
    return fail("focal.min_change_fraction must be in [0, 1)");
  }
  return true;
}

std::optional<FocalPrior> FocalPriorFromMetadata(const ImageMetadata& m,
                                                 const FocalOptions& options) {
  if (m.width <= 0 || m.height <= 0) return std::nullopt;
  FocalPrior prior;
  if (m.focal_length_mm && *m.focal_length_mm > 0 && m.focal_plane_px_per_mm &&
      *m.focal_plane_px_per_mm > 0) {
    prior.focal_px = *m.focal_length_mm * *m.focal_plane_px_per_mm;
    prior.sigma_px = options.focal_plane_sigma_fraction * prior.focal_px;
    prior.source = "exif_focal_plane";
    return prior;
  }
  const auto focal_px = m.FocalLengthPixels();
  if (!focal_px) return std::nullopt;
  const double f35 = *m.focal_length_35mm;
  prior.focal_px = *focal_px;
  // EXIF holds whole millimetres: a uniform rounding of +-0.5 mm.
  const double rounding = 0.5 / std::sqrt(3.0) / f35;
  prior.sigma_px = std::hypot(rounding, options.convention_sigma_fraction) * prior.focal_px;
  prior.source = "exif_35mm";
  return prior;
}

std::optional<BundleAdjusterSummary> ParseBundleAdjusterSummary(const std::string& text) {
  static const std::regex residuals(R"(Residuals\s*:\s*([0-9]+))");
  static const std::regex initial(R"(Initial cost\s*:\s*([0-9.eE+-]+)\s*\[px\])");
  static const std::regex final_cost(R"(Final cost\s*:\s*([0-9.eE+-]+)\s*\[px\])");
  // The last report counts (COLMAP prints one per adjustment).
  auto last = [&](const std::regex& re) -> std::optional<std::string> {
    std::optional<std::string> found;
    for (std::sregex_iterator it(text.begin(), text.end(), re), end; it != end; ++it) {
      found = (*it)[1].str();
    }
    return found;
  };
  const auto n = last(residuals);
  const auto c0 = last(initial);
  const auto c1 = last(final_cost);
  if (!n || !c0 || !c1) return std::nullopt;
  BundleAdjusterSummary s;
  try {
    s.num_residuals = std::stoll(*n);
    s.initial_cost_px = std::stod(*c0);
    s.final_cost_px = std::stod(*c1);
  } catch (const std::exception&) {
    return std::nullopt;
  }
  if (s.num_residuals <= 0 || !std::isfinite(s.final_cost_px) || s.final_cost_px < 0) {
    return std::nullopt;
  }
  return s;
}

FocalWeighing WeighFocal(const FocalProfile& p, const FocalPrior& prior,
                         const FocalOptions& options) {
  FocalWeighing w;
  const double d = (p.held_px - p.free_px) / p.free_px;
  w.rms_rise_fraction = p.free_cost_px > 0 ? p.held_cost_px / p.free_cost_px - 1.0 : 0.0;
  const double inf = std::numeric_limits<double>::infinity();
  if (w.rms_rise_fraction <= 0.0 || d == 0.0) {
    w.data_sigma_px = inf;
  } else {
    const double c = w.rms_rise_fraction / (d * d);
    w.data_sigma_px = std::sqrt(options.rms_tolerance_fraction / c) * p.free_px;
  }
  const double w_prior = 1.0 / (prior.sigma_px * prior.sigma_px);
  const double w_data =
      std::isfinite(w.data_sigma_px) ? 1.0 / (w.data_sigma_px * w.data_sigma_px) : 0.0;
  w.focal_px = (w_data * p.free_px + w_prior * prior.focal_px) / (w_data + w_prior);
  w.sigma_px = 1.0 / std::sqrt(w_data + w_prior);
  const double both =
      std::isfinite(w.data_sigma_px) ? std::hypot(w.data_sigma_px, prior.sigma_px) : inf;
  w.disagreement_sigmas = std::abs(p.free_px - prior.focal_px) / both;
  return w;
}

Json JsonFromFocalReport(const FocalReport& r) {
  Json j;
  j["status"] = r.status;
  j["reason"] = r.reason;
  auto finite = [](double v) { return std::isfinite(v) ? Json(v) : Json(nullptr); };
  if (r.prior) {
    j["prior"] = {{"focal_px", r.prior->focal_px},
                  {"sigma_px", r.prior->sigma_px},
                  {"source", r.prior->source}};
  } else {
    j["prior"] = nullptr;
  }
  j["colmap_px"] = r.colmap_px > 0 ? Json(r.colmap_px) : Json(nullptr);
  if (r.weighing) {
    const FocalWeighing& w = *r.weighing;
    j["data_sigma_px"] = finite(w.data_sigma_px);
    j["weighed_px"] = w.focal_px;
    j["weighed_sigma_px"] = w.sigma_px;
    j["rms_rise_at_prior"] = w.rms_rise_fraction;
    j["disagreement_sigmas"] = finite(w.disagreement_sigmas);
  }
  j["final_px"] = r.final_px > 0 ? Json(r.final_px) : Json(nullptr);
  j["final_cost_px"] = r.final_cost_px > 0 ? Json(r.final_cost_px) : Json(nullptr);
  j["time_s"] = r.time_s;
  return j;
}

namespace {

// The focal of a camera (fx for the models with two).
double FocalOf(const Camera& camera) { return camera.params.at(0); }

void SetFocal(Camera* camera, double focal_px) {
  const double ratio = focal_px / camera->params.at(0);
  camera->params[0] = focal_px;
  if (camera->model == CameraModelId::kPinhole || camera->model == CameraModelId::kOpenCV) {
    camera->params[1] *= ratio;  // fy keeps its aspect
  }
}

}  // namespace

BundleAdjusted RunBundleAdjuster(const std::string& colmap, const ColmapModel& model,
                                 bool refine_focal, bool refine_extra_params, const fs::path& dir,
                                 const std::string& stage, const fs::path& log_dir,
                                 std::vector<ColmapStageReport>* stages) {
  const fs::path in = dir / (stage + "_in"), out = dir / stage;
  std::error_code ec;
  fs::remove_all(in, ec);
  fs::remove_all(out, ec);
  fs::create_directories(in);
  fs::create_directories(out);
  WriteColmapModelBinary(model, in);
  const std::vector<std::string> argv = {colmap,
                                         "bundle_adjuster",
                                         "--input_path",
                                         in.string(),
                                         "--output_path",
                                         out.string(),
                                         "--BundleAdjustment.refine_focal_length",
                                         refine_focal ? "1" : "0",
                                         "--BundleAdjustment.refine_principal_point",
                                         "0",
                                         "--BundleAdjustment.refine_extra_params",
                                         refine_extra_params ? "1" : "0"};
  const std::string log = (log_dir / (stage + ".log")).string();
  stages->push_back(RunColmapStage(stage, argv, log, 0, ProgressCallback()));
  const auto summary = ParseBundleAdjusterSummary(ReadFileToString(log));
  if (!summary) throw NoAnswer("COLMAP's bundle_adjuster printed no report; see " + log);
  BundleAdjusted a{ReadColmapModelBinary(out), *summary};
  fs::remove_all(in, ec);
  return a;
}

FocalReport WeighModelFocal(const std::string& colmap, const FocalPrior& prior,
                            const FocalOptions& options, const fs::path& work_dir,
                            const fs::path& log_dir, ColmapModel* model,
                            std::vector<ColmapStageReport>* stages) {
  const Stopwatch watch;
  FocalReport report;
  report.prior = prior;
  if (model->cameras.size() != 1) {
    report.reason = std::to_string(model->cameras.size()) + " cameras (one is weighed)";
    return report;
  }
  report.colmap_px = FocalOf(model->cameras[0]);
  fs::create_directories(work_dir);
  const BundleAdjusted free =
      RunBundleAdjuster(colmap, *model, true, true, work_dir, "focal_free", log_dir, stages);
  ColmapModel at_prior = free.model;
  SetFocal(&at_prior.cameras[0], prior.focal_px);
  const BundleAdjusted held =
      RunBundleAdjuster(colmap, at_prior, false, true, work_dir, "focal_at_prior", log_dir, stages);
  FocalProfile profile;
  profile.free_px = FocalOf(free.model.cameras[0]);
  profile.free_cost_px = free.summary.final_cost_px;
  profile.held_px = prior.focal_px;
  profile.held_cost_px = held.summary.final_cost_px;
  report.weighing = WeighFocal(profile, prior, options);
  const double weighed = report.weighing->focal_px;
  if (std::abs(weighed - profile.free_px) <= options.min_change_fraction * profile.free_px) {
    report.status = "kept";
    report.reason = "the reconstruction fixes the focal (sigma " +
                    FormatFixed(report.weighing->data_sigma_px, 1) + " px)";
    *model = free.model;
    report.final_px = profile.free_px;
    report.final_cost_px = profile.free_cost_px;
    report.final_num_residuals = free.summary.num_residuals;
  } else if (std::abs(weighed - prior.focal_px) <= options.min_change_fraction * prior.focal_px) {
    report.status = "adjusted";
    *model = held.model;
    report.final_px = prior.focal_px;
    report.final_cost_px = profile.held_cost_px;
    report.final_num_residuals = held.summary.num_residuals;
  } else {
    ColmapModel at_weighed = free.model;
    SetFocal(&at_weighed.cameras[0], weighed);
    BundleAdjusted last = RunBundleAdjuster(colmap, at_weighed, false, true, work_dir,
                                            "focal_weighed", log_dir, stages);
    report.status = "adjusted";
    *model = std::move(last.model);
    report.final_px = weighed;
    report.final_cost_px = last.summary.final_cost_px;
    report.final_num_residuals = last.summary.num_residuals;
  }
  if (report.status == "adjusted") {
    report.reason = "COLMAP's focal " + FormatFixed(profile.free_px, 1) + " px moved to " +
                    FormatFixed(report.final_px, 1) + " px towards the EXIF's " +
                    FormatFixed(prior.focal_px, 1) + " px (holding the EXIF's raises the RMS " +
                    FormatFixed(100.0 * report.weighing->rms_rise_fraction, 2) +
                    "%: the flight does not fix the focal, and the camera heights move with it)";
  }
  report.time_s = watch.Seconds();
  return report;
}

}  // namespace geoalign
