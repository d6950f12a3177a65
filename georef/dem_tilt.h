#pragma once
// The DEM as a gravity cue: the reconstructed ground, put on the map by the
// registration, against a DEM's heights. A levelling that is off gravity by
// an angle leaves the model's ground tilted against the DEM by that angle
// (cameras h metres up then sit h x angle off, all one way); a robust plane
// fit of the height differences measures it, with a sigma from the fit and
// the DEM's own accuracy, and it is combined with the levelling's own tilt
// sigma (inverse variance) into the correction georef applies.

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/json_io.h"
#include "core/transforms.h"

namespace geoalign {

struct DemTiltOptions {
  bool enabled = true;
  // The DEM's height error that does not average out over a footprint
  // (metres, one sigma, e.g. a DEM tile's own tilt): the floor of the cue.
  double dem_systematic_sigma_m = 0.5;
  // The reconstruction's own bend (doming, a long flight's drift) that the
  // plane fit reads as a lean (degrees, one sigma). 0.1 from the bench's two
  // high flights with a DEM (the cue was 0.04 and about 0.1 degrees off);
  // not calibrated over more.
  double model_shape_sigma_deg = 0.1;
  // Huber threshold of the height differences (metres): trees, buildings and
  // DSM/DTM differences weigh less beyond it.
  double huber_m = 1.0;
  // At most this many ground points are used; fewer than min_points: no cue.
  int max_points = 20000;
  int min_points = 30;
  // Independent samples at most (the DEM's errors correlate between posts).
  int max_independent_samples = 400;
  bool IsValid(std::string* error) const;
};

// One ground point: where it lies (local east/north metres from the georef
// origin) and its height difference model - DEM (metres).
struct GroundHeightDifference {
  Eigen::Vector2d east_north = Eigen::Vector2d::Zero();
  double model_minus_dem_m = 0;
};

struct DemTiltReport {
  std::string status = "unused";  // "ok", "unused", "failed"
  std::string reason;
  int num_points = 0;
  // The fit: d = slope . east_north + offset (slope dimensionless, east and north).
  Eigen::Vector2d slope_en = Eigen::Vector2d::Zero();
  double offset_m = 0;
  double residual_sigma_m = 0;  // robust (MAD) scatter of the differences
  double tilt_deg = 0;          // atan(|slope|): how far the model's ground leans
  double sigma_deg = 0;         // its one sigma
  // The combination with the levelling: the share of the slope corrected
  // (inverse-variance weight), the tilt sigma after it, and whether the two
  // disagree beyond three sigma.
  double weight = 0;
  double combined_sigma_deg = 0;
  bool disagrees = false;
  double correction_deg = 0;
  // The dome: d = offset + slope . x + dome |x|^2 over the same points (x
  // from their centroid), the curvature a near-nadir block's radial
  // distortion bends its ground by (reconstruct/distortion.h). 1/m, with its
  // one sigma: the fit's and a DEM error of dem_systematic_sigma_m shaped
  // like the dome, in quadrature. Zero sigma when not fitted.
  double dome_per_m = 0;
  double dome_sigma_per_m = 0;
};

// Robust plane fit (Ceres, Huber loss) of the differences, and a second
// fit with the dome term; `level_sigma_deg`
// (the levelling's, nullopt when unknown) weighs it against the cue.
DemTiltReport FitDemTilt(const std::vector<GroundHeightDifference>& differences,
                         std::optional<double> level_sigma_deg, const DemTiltOptions& options);

// The rotation of the leveled frame about `center_leveled` (on the ground,
// z = 0) that takes out `slope` (the model's ground rise per metre, expressed
// along the leveled x and y axes): applied after leveled_from_model.
Sim3 LeveledCorrectionFor(const Eigen::Vector2d& slope_leveled,
                          const Eigen::Vector2d& center_leveled);

Json JsonFromDemTiltReport(const DemTiltReport& r);

}  // namespace geoalign
