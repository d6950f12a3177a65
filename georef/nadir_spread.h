#pragma once
// The cameras' spread over the ground, read from their tilts.
//
// On a near-nadir block the lens's radial distortion k1 and the cameras'
// spread trade off (reconstruct/distortion.h): with k1 wrong, the cameras sit
// a fraction d of their distance from the block's centre too far out (d > 0)
// or in, and each is tilted so that its principal ray still meets the ground
// where the true camera's does (the 300 m grid of docs/benchmarks.md: 0.06 m
// median). A camera flown pointing straight down (a gimbal's nadir hold, a
// survey mount) then leans in the model by -d x (its offset from the
// centre) / (its height above the ground). Over a block, the trend of the
// leans against the positions measures d, with a sigma from the leans'
// scatter about the trend: no GPS and no DEM needed. On the bench's six grid
// flights the trend minus the true cameras' own trend was the spread error
// to 0.02-0.3%.
//
// Fitted beside the trend, and left out of it: a constant lean in the
// levelled frame (the levelling's own tilt) and, when the photos were taken
// at more than one heading, a constant lean in the camera's frame (a mount
// or principal point off nadir, which alternates on a serpentine grid).
// Oblique photos are not used (an orbit's inward look is no spread); a flight
// whose camera looks systematically in or out in proportion to its distance
// from the centre would read as a spread error, and nothing here can tell.

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/json_io.h"

namespace geoalign {

struct NadirSpreadOptions {
  bool enabled = true;
  // Photos whose principal ray is further than this from the levelled -Z are
  // not used.
  double max_off_nadir_deg = 10.0;
  // Fewer usable photos than this: no measurement.
  int min_cameras = 8;
  // The least scatter of the leans assumed (degrees per axis, 1 sigma): a
  // gimbal's hold and the model's own orientation error; keeps photos that
  // happen to be exactly level from claiming an exact spread.
  double min_lean_sigma_deg = 0.1;
  // A photo whose lean is further than this many sigmas from the fit is left
  // out, and the fit made again (at most three rounds).
  double outlier_sigmas = 3.0;
  // The camera-frame lean is fitted only when the photos' headings are this
  // spread out at least (1 - the mean resultant length of their image-right
  // axes: 0 for one heading, 1 for a serpentine grid's two).
  double min_heading_spread = 0.2;
  bool IsValid(std::string* error) const;
};

// One photo in the levelled frame (+Z up): its centre and its attitude (the
// camera's axes as columns: +X image right, +Y image down, +Z the viewing
// direction; a rotation).
// With the photo's gimbal attitude (DJI XMP, core/gimbal.h's DownInCamera):
// gravity's up in the camera's frame as the gimbal recorded it. When every
// usable photo has one, the leans are taken from where the gimbal says each
// photo looked, not from nadir (a gimbal's record scatters less than its hold).
struct LeaningCamera {
  Eigen::Vector3d center_leveled = Eigen::Vector3d::Zero();
  // Nadir by default: image right east, viewing down.
  Eigen::Matrix3d leveled_from_camera = Eigen::Vector3d(1.0, -1.0, -1.0).asDiagonal();
  std::optional<Eigen::Vector3d> gimbal_up_in_camera;
};

struct NadirSpreadReport {
  std::string status = "unused";  // "ok" or "unused" (reason says why)
  std::string reason;
  int num_cameras = 0;  // given
  int num_nadir = 0;    // within max_off_nadir_deg and above the ground
  int num_used = 0;     // after the outliers
  double median_off_nadir_deg = 0;
  std::string reference = "nadir";  // the leans are from: "nadir" or "gimbal"
  bool camera_frame_lean = false;   // whether it was fitted
  double lean_sigma_deg = 0;        // per axis, of the fit's residuals, at least the floor
  double spread_rel = 0;            // d: the cameras' spread over the ground, minus one
  double spread_sigma_rel = 0;      // its one sigma
  Eigen::Vector2d center_leveled = Eigen::Vector2d::Zero();  // the used photos' mean XY
};

// `ground_height_leveled`: the levelled Z of the ground under the block (the
// heights above it weigh the leans; a sloping ground's change of height is a
// second-order effect on d).
NadirSpreadReport MeasureSpreadFromLeans(const std::vector<LeaningCamera>& cameras,
                                         double ground_height_leveled,
                                         const NadirSpreadOptions& options);

// georef.json `uncertainty.camera_spread_nadir` (docs/reference.md).
Json JsonFromNadirSpreadReport(const NadirSpreadReport& r);
NadirSpreadReport NadirSpreadReportFromJson(const Json& j);  // absent fields: defaults

}  // namespace geoalign
