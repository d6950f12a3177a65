#pragma once
// The radial distortion and the cameras' spread over the ground trade off on
// near-nadir flights: a bundle adjustment can pull every camera towards the
// block's centre (or push it out), tilt it so that it still sees the same
// ground, and absorb the rest in the radial term k1, at almost no cost in
// reprojection error. The ground stays right (the registration measures it);
// the cameras away from the centre move by a fraction of their distance from
// it. Measured on a generated 300 m grid: COLMAP's k1 -0.028 against the true
// -0.02, the cameras' spread 1.6% short of the ground's (2.4 m at the block's
// edge), the RMS reprojection error 0.01% lower than at the true k1.
//
// No metadata knows k1, so this measures how well the flight fixes it instead:
// one more bundle adjustment with k1 held a step away, the rise of the
// reprojection error turned into k1's sigma (the change that raises the RMS
// by DistortionOptions::rms_tolerance_fraction), and the change of the
// cameras' spread against the points' per unit of k1. Their product is the
// relative sigma of the cameras' spread, which georef adds to each camera's
// error budget in proportion to its distance from the centre. The same two
// models give the points' dome per unit of k1, which a DEM measures (georef).
// The model is left as it was.

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "core/json_io.h"
#include "reconstruct/colmap_driver.h"
#include "reconstruct/colmap_model.h"
#include "reconstruct/focal.h"

namespace geoalign {

struct DistortionOptions {
  bool enabled = true;
  // The step of k1 (in normalized image coordinates) of the profile.
  double k1_step = 0.01;
  // The rise of the RMS reprojection error that the measurements' systematic
  // errors can hide, for k1: 0.1% (the true k1 of the bench's generated
  // flights raised it by 0.02-0.5%; see above).
  double rms_tolerance_fraction = 0.001;
  // A flight that leaves the spread less determined than this reports this
  // (the relative sigma of the cameras' spread is capped).
  double max_spread_sigma_rel = 0.2;

  bool IsValid(std::string* error) const;
};

// The two bundle adjustments' outcome and what they imply.
struct DistortionProfile {
  double k1 = 0.0;       // the model's (free)
  double k1_step = 0.0;  // held at k1 + k1_step
  double free_cost_px = 0.0;
  double held_cost_px = 0.0;
  int64_t num_residuals = 0;
  // The cameras' spread over the points' between the two models, minus one.
  double spread_change_rel = 0.0;
  // The points' dome (DomeChangePerUnit) between the two models, per unit
  // of the input model: what a DEM sees of k1 (georef/dem_tilt.h).
  double dome_change_per_unit = 0.0;
};

struct DistortionWeighing {
  double k1_sigma = 0.0;                 // capped where the profile is flat
  double spread_per_k1 = 0.0;            // spread_change_rel / k1_step
  double camera_spread_sigma_rel = 0.0;  // |spread_per_k1| x k1_sigma, capped
  bool capped = false;
  double dome_per_k1 = 0.0;  // dome_change_per_unit / k1_step (1 / model unit)
};

// sigma(k1) = step x sqrt(tolerance / rise), the rise being held / free RMS
// - 1 (the profile taken as quadratic about COLMAP's minimum); capped where
// the profile is flat.
DistortionWeighing WeighDistortionProfile(const DistortionProfile& profile,
                                          const DistortionOptions& options);

// The relative scale of `b`'s camera centres about `a`'s, over that of the
// points (matched by id), minus one; 0 when fewer than three of either match.
double SpreadChangeRel(const ColmapModel& a, const ColmapModel& b);

// The change of the points' dome from `a` to `b` (by id, b put on a by
// the best similarity): the curvature c of the height differences along the
// normal of a's points (towards its cameras), fitted as z = c0 + c1 x + c2 y
// + c (x^2 + y^2) over that plane, robustly, in 1 / unit of `a`; 0 when
// fewer than ten points match.
double DomeChangePerUnit(const ColmapModel& a, const ColmapModel& b);

// reconstruct.json's `distortion` block.
struct DistortionReport {
  // "not_checked" (disabled, several cameras, no radial term) or "measured".
  std::string status = "not_checked";
  std::string reason;
  DistortionProfile profile;
  DistortionWeighing weighing;
  double time_s = 0.0;
};
Json JsonFromDistortionReport(const DistortionReport& report);

// The profile of `model`'s single camera's k1 (the focal held when
// `focal_held`); logs in `log_dir`, models in `work_dir`. The COLMAP runs are
// appended to `stages`. Throws like RunColmapStage when COLMAP fails.
// `at_minimum`: `model` is already the outcome of the free adjustment (the
// focal weighing's last run, with the same parameters refined), whose
// summary this is; the profile then runs only the held one.
DistortionReport ProfileModelDistortion(const std::string& colmap_executable,
                                        const DistortionOptions& options, bool focal_held,
                                        const std::filesystem::path& work_dir,
                                        const std::filesystem::path& log_dir,
                                        const ColmapModel& model,
                                        std::vector<ColmapStageReport>* stages,
                                        const std::optional<BundleAdjusterSummary>& at_minimum);

}  // namespace geoalign
