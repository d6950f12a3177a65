#pragma once
// Which way is up in an SfM model, and the levelled frame built on it.
//
// The ground plane's normal is "up" only where the ground is flat. A flight
// over sloping ground (Brighton Beach runs 3.5 degrees down towards Lake
// Superior) levelled on the ground normal is tilted by the slope against
// gravity, and satellite images look along gravity. So the levelled +Z is
// gravity when the photos say where it is:
//   1. "gps_vertical": an unconstrained Sim3 from the model's camera centres to
//      local ENU (EXIF GPS; DJI barometric relative altitude when present),
//      used when the standard error of its vertical is small (accurate
//      altitudes over a wide flight; EXIF GPS altitudes of +-3 m over a small
//      flight are not).
//   2. "gimbal": the gravity direction each photo's gimbal pitch/roll (DJI
//      XMP) gives in the camera frame, through the model's camera rotations,
//      averaged over the photos.
//   3. "ground_normal": the ground plane's normal (no usable gravity cue).
// In every case the ground plane passes through Z = 0 at its inlier centroid
// (X = Y = 0 there), +Z points up towards the cameras, scale 1.

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "core/json_io.h"
#include "core/transforms.h"
#include "reconstruct/ground_plane.h"

namespace geoalign {

enum class LevelUp {
  kAuto,          // gravity (gps_vertical, then gimbal) when usable, else the ground normal
  kGroundNormal,  // always the ground plane's normal
};
std::string LevelUpName(LevelUp up);
// "auto", "ground"; throws std::invalid_argument.
LevelUp LevelUpFromName(const std::string& name);

struct GravityOptions {
  // GPS vertical: RANSAC inlier threshold on camera centres (m), the fewest
  // inlier cameras, and the largest standard error of the vertical accepted.
  double gps_inlier_threshold_m = 5.0;
  int min_num_cameras = 5;
  double max_gps_sigma_deg = 0.5;
  // Gimbal: the share of registered photos that must carry gimbal pitch and
  // roll; photos further than `gimbal_outlier_deg` from the mean are dropped;
  // accepted when the standard error of the mean is below `max_gimbal_sigma_deg`.
  double min_gimbal_fraction = 0.8;
  double gimbal_outlier_deg = 5.0;
  double max_gimbal_sigma_deg = 0.5;
  // The two gravity estimates disagreeing by more than this is reported as a
  // warning (a miscalibrated gimbal, bad altitudes or a distorted model).
  double max_disagreement_deg = 2.0;

  bool IsValid(std::string* error) const;
};

struct GravityEstimate {
  bool success = false;
  std::string source;  // "gps_vertical" or "gimbal"
  std::string reason;  // why not usable (also set, with success, for nothing)
  Eigen::Vector3d up_model = Eigen::Vector3d::Zero();  // unit, model frame
  double sigma_deg = 0.0;                              // standard error of the direction
  int num_cameras = 0;                                 // used (inliers)
  // gps_vertical: rms of the vertical residuals (m); gimbal: rms angle of the
  // photos' gravity directions about their mean (deg).
  double rms_residual = 0.0;
};

// The gravity direction ("down", unit) in COLMAP's camera frame (x right, y
// down, z along the optical axis) for DJI gimbal angles: pitch -90 looks
// straight down, 0 at the horizon; roll about the gimbal's forward axis
// (yaw does not change where gravity is in the camera frame).
Eigen::Vector3d DownInCameraFromGimbal(double pitch_deg, double roll_deg);

// `model_centers[i]` and `lat_lon_alt[i]` (degrees, metres of any consistent
// datum) of camera i.
GravityEstimate GravityFromGps(const std::vector<Eigen::Vector3d>& model_centers,
                               const std::vector<Eigen::Vector3d>& lat_lon_alt,
                               const GravityOptions& options = {});

// `cam_from_model[i]` of every registered photo, with its gimbal pitch and
// roll when the photo carries them. `num_photos` is the number of registered
// photos (those without gimbal data count against min_gimbal_fraction).
struct GimbalObservation {
  Eigen::Quaterniond cam_from_model = Eigen::Quaterniond::Identity();
  double pitch_deg = -90.0, roll_deg = 0.0;
};
GravityEstimate GravityFromGimbal(const std::vector<GimbalObservation>& observations,
                                  int num_photos, const GravityOptions& options = {});

// leveled_from_model for a given up direction (model frame): the smallest
// rotation taking `up_model` to +Z, then the translation putting
// `origin_model` at (0, 0, 0).
Sim3 LeveledFromUp(const Eigen::Vector3d& up_model, const Eigen::Vector3d& origin_model);

struct LevelingReport {
  bool success = false;
  std::string reason;
  std::string up_source;  // "gps_vertical", "gimbal" or "ground_normal"
  Eigen::Vector3d up_model = Eigen::Vector3d::Zero();
  Sim3 leveled_from_model;
  // The ground plane in the levelled frame: its slope against the levelled
  // +Z and the direction (levelled X, Y; unit) in which it falls.
  double ground_slope_deg = 0.0;
  Eigen::Vector2d ground_downhill_leveled = Eigen::Vector2d::Zero();
  GravityEstimate gps, gimbal;
  // Angle between the two gravity estimates when both succeeded, else -1.
  double gravity_disagreement_deg = -1.0;
  std::vector<std::string> warnings;
};

// Chooses up (gps_vertical, gimbal, ground normal in that order for kAuto)
// and builds leveled_from_model with the ground plane through Z = 0 at its
// inlier centroid. `ground` must be a successful fit.
LevelingReport ChooseLeveling(const GroundPlaneReport& ground,
                              const std::vector<Eigen::Vector3d>& ground_inlier_points,
                              const GravityEstimate& gps, const GravityEstimate& gimbal,
                              LevelUp mode, const GravityOptions& options = {});

Json JsonFromGravityEstimate(const GravityEstimate& g);
Json JsonFromLevelingReport(const LevelingReport& report);

}  // namespace geoalign
