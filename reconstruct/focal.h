#pragma once
// The focal length and the flight height trade off on near-nadir flights over
// low relief: COLMAP's bundle adjustment can move the focal by 5-20% at almost
// no cost in reprojection error (the real Brighton photos: 2808 px against the
// lens's 2340 px; their heights 17% high), and every camera height moves with
// it. The photo's EXIF knows the lens. This weighs the two: the focal the data
// prefer, with a sigma from how much the reprojection error rises when the
// focal is held at the EXIF's, against the EXIF's own sigma; the adjusted
// focal is then held fixed in a last bundle adjustment.

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "core/json_io.h"
#include "reconstruct/colmap_driver.h"
#include "reconstruct/colmap_model.h"

namespace geoalign {

struct ImageMetadata;

struct FocalOptions {
  bool enabled = true;
  // Sigma of a focal from the 35 mm equivalent, beyond its rounding to whole
  // millimetres: the equivalence conventions (diagonal or width, crop modes)
  // differ by about 2%.
  double convention_sigma_fraction = 0.02;
  // Sigma of a focal from the focal-plane resolution (FocalLength x
  // FocalPlaneXResolution: the sensor's own pixel pitch).
  double focal_plane_sigma_fraction = 0.005;
  // The rise of the RMS reprojection error that systematic errors of the
  // camera model (distortion terms, rolling shutter) can hide: a focal that
  // raises it by less is not one the data reject. The data's sigma is the
  // focal change that raises it by this much.
  double rms_tolerance_fraction = 0.01;
  // Adjusted focals closer than this to COLMAP's leave its model as it is.
  double min_change_fraction = 0.002;

  bool IsValid(std::string* error) const;
};

// The focal the photo's metadata implies, in pixels of the full image.
struct FocalPrior {
  double focal_px = 0.0;
  double sigma_px = 0.0;
  std::string source;  // "exif_focal_plane" or "exif_35mm"
};

// From FocalLength x FocalPlaneXResolution when both are there, else from the
// 35 mm equivalent (ImageMetadata::FocalLengthPixels); nullopt without either.
std::optional<FocalPrior> FocalPriorFromMetadata(const ImageMetadata& metadata,
                                                 const FocalOptions& options);

// What COLMAP's bundle_adjuster prints at the end ("Residuals : N",
// "Initial cost : c [px]", "Final cost : c [px]"); nullopt when the text has
// no report.
struct BundleAdjusterSummary {
  int64_t num_residuals = 0;
  double initial_cost_px = 0.0;
  double final_cost_px = 0.0;
};
std::optional<BundleAdjusterSummary> ParseBundleAdjusterSummary(const std::string& log_text);

// One run of COLMAP's bundle_adjuster on `model` (the principal point held;
// the focal and the distortion terms refined or held) in `dir`/`stage`, its
// log `log_dir`/`stage`.log, appended to `stages`. Throws like RunColmapStage
// when COLMAP fails, NoAnswer when it prints no report.
struct BundleAdjusted {
  ColmapModel model;
  BundleAdjusterSummary summary;
};
BundleAdjusted RunBundleAdjuster(const std::string& colmap_executable, const ColmapModel& model,
                                 bool refine_focal, bool refine_extra_params,
                                 const std::filesystem::path& dir, const std::string& stage,
                                 const std::filesystem::path& log_dir,
                                 std::vector<ColmapStageReport>* stages);

// The two bundle adjustments' outcome: free (COLMAP's focal) and held at the prior.
struct FocalProfile {
  double free_px = 0.0;
  double free_cost_px = 0.0;
  double held_px = 0.0;  // the prior's focal
  double held_cost_px = 0.0;
};

struct FocalWeighing {
  double data_sigma_px = 0.0;  // infinite when holding the prior cost nothing
  double focal_px = 0.0;       // the inverse-variance combination
  double sigma_px = 0.0;
  double rms_rise_fraction = 0.0;    // held / free RMS - 1
  double disagreement_sigmas = 0.0;  // |free - prior| over the two sigmas combined
};

// The RMS rises as (1 + c d^2) for a fractional focal change d (the profile
// is quadratic about COLMAP's minimum); the data's sigma is the change that
// raises it by options.rms_tolerance_fraction.
FocalWeighing WeighFocal(const FocalProfile& profile, const FocalPrior& prior,
                         const FocalOptions& options);

// reconstruct.json's `focal` block.
struct FocalReport {
  // "not_checked" (no EXIF focal, several cameras, disabled), "kept"
  // (COLMAP's focal stands) or "adjusted" (held at the weighed focal).
  std::string status = "not_checked";
  std::string reason;
  std::optional<FocalPrior> prior;
  double colmap_px = 0.0;  // after the mapper
  std::optional<FocalWeighing> weighing;
  double final_px = 0.0;
  double final_cost_px = 0.0;
  // The last adjustment's residual count: with final_cost_px, the summary of
  // the minimum the model is at (its focal refined when "kept", held when
  // "adjusted"; the distortion terms refined).
  int64_t final_num_residuals = 0;
  double time_s = 0.0;
};
Json JsonFromFocalReport(const FocalReport& report);

// Weighs the focal of `model`'s single camera against `prior` with COLMAP's
// bundle_adjuster (free, then held at the prior; logs in `log_dir`, models in
// `work_dir`, replaced) and, when the weighed focal differs, replaces `model`
// by the bundle adjustment holding it. The COLMAP runs are appended to
// `stages`. Throws like RunColmapStage when COLMAP fails.
FocalReport WeighModelFocal(const std::string& colmap_executable, const FocalPrior& prior,
                            const FocalOptions& options, const std::filesystem::path& work_dir,
                            const std::filesystem::path& log_dir, ColmapModel* model,
                            std::vector<ColmapStageReport>* stages);

}  // namespace geoalign
