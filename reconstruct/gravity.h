#pragma once
// Which way is up in an SfM model, and the levelled frame built on it.
//
// The ground plane's normal is "up" only where the ground is flat. A flight
// over sloping ground (Brighton Beach runs 3.5 degrees down towards Lake
// Superior) levelled on the ground normal is tilted by the slope against
// gravity, satellite images look along gravity, and the tilt times the
// flight height is how far every camera lands off (2.5 degrees at 270 m is
// 12 m). So the levelled +Z is gravity, estimated from every cue the flight
// offers, each with its standard error, and the cues weighed, not chosen:
//   1. "flight_plane": survey drones fly waypoint missions at a constant
//      (barometric) altitude, so the plane of the reconstructed camera centres
//      (grid) or the circle of an orbit is level. Used when the flight really
//      was level: the centres' scatter off the plane is small against the
//      height above ground (a terrain-following or descending flight is not
//      level and fails that test); needs no GPS.
//   2. "gps_vertical": an unconstrained Sim3 from the model's camera centres to
//      local ENU (EXIF GPS; DJI barometric relative altitude when present).
//      Its error model knows that altitudes drift along a flight (a slow
//      drift across the flight is a tilt, which independent noise would
//      average away): sigma combines the heights' scatter with the drift over
//      the flight's extent.
//   3. "gimbal": the gravity direction each photo's gimbal pitch/roll (DJI
//      XMP) gives in the camera frame, through the model's camera rotations,
//      averaged over the photos, with a calibration bias floor.
// The usable cues are combined by inverse variance; where they disagree
// beyond their sigmas, the levelling says so (a warning) and the combined
// sigma is widened to cover the disagreement (the Birge ratio).
//   4. "ground_normal": the ground plane's normal, only when no gravity cue is
//      usable; its sigma is then the slope the ground may have
//      (GravityOptions::ground_normal_sigma_deg), which the outputs carry
//      as height x slope uncertainty.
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
  kAuto,          // gravity (the cues combined) when any is usable, else the ground normal
  kGroundNormal,  // always the ground plane's normal
};
std::string LevelUpName(LevelUp up);
// "auto", "ground"; throws std::invalid_argument.
LevelUp LevelUpFromName(const std::string& name);

struct GravityOptions {
  // GPS vertical: RANSAC inlier threshold on camera centres (m), the fewest
  // inlier cameras, and the largest standard error of the vertical accepted.
  double gps_inlier_threshold_m = 5.0;
  // Then the inliers re-chosen within this many of the residuals' own robust
  // sigmas when that is wider (core RansacInliersByNoise): GNSS heights
  // scatter by metres, and a threshold near that noise drops honest fixes,
  // so that the heights' scatter (and the vertical's sigma) reads too small.
  // 0: off.
  double gps_noise_sigmas = 3.5;
  int min_num_cameras = 5;
  double max_gps_sigma_deg = 1.0;
  // How far the altitudes may drift (m, one sigma) over a flight: GNSS
  // altitudes wander by metres over minutes (multipath, satellite geometry);
  // a barometer (DJI RelativeAltitude) by decimetres.
  double gnss_altitude_drift_m = 2.0;
  double baro_altitude_drift_m = 0.3;
  // GNSS heights scatter more than GNSS positions (VDOP is about 1.5-2 x
  // HDOP): the photos' height scatter is taken as at least this many times
  // their horizontal residual (per axis). The heights' own residual is a poor
  // estimate on a small flight: the fit's tilt absorbs part of the noise it
  // should measure. Not applied to barometric heights.
  double gnss_vertical_per_horizontal = 1.5;
  // Gimbal: the share of registered photos that must carry gimbal pitch and
  // roll; photos further than `gimbal_outlier_deg` from the mean are dropped;
  // the standard error of the mean, with `gimbal_bias_deg` (an IMU/gimbal
  // calibration offset that averaging does not remove) added in quadrature,
  // must be below `max_gimbal_sigma_deg`.
  double min_gimbal_fraction = 0.8;
  double gimbal_outlier_deg = 5.0;
  double gimbal_bias_deg = 0.3;
  double max_gimbal_sigma_deg = 1.5;
  // Flight plane: the camera centres within `flight_plane_inlier_fraction` of
  // the height above ground of a RANSAC plane are its inliers, at least
  // `min_flight_plane_fraction` of the cameras; the flight was level when
  // their rms distance from it is under `max_flight_plane_rms_fraction` of
  // the height above ground. An altitude hold is good to about
  // `flight_altitude_hold_fraction` of the height (a barometer's drift,
  // wind), which bounds the sigma from below like the GPS drift.
  double flight_plane_inlier_fraction = 0.03;
  double min_flight_plane_fraction = 0.7;
  double max_flight_plane_rms_fraction = 0.01;
  double flight_altitude_hold_fraction = 0.003;
  double max_flight_plane_sigma_deg = 1.0;
  // A flight plane further than this from the ground's is a climbing or
  // descending flight (or a model bent out of shape), not a level one.
  double max_flight_plane_ground_angle_deg = 15.0;
  // The ground normal as the last resort: the slope the ground may have
  // against gravity (one sigma), carried into the outputs' error bars.
  double ground_normal_sigma_deg = 2.5;
  // Two cues further apart than this many of their combined sigmas disagree
  // (a warning: a miscalibrated gimbal, bad altitudes, a flight that was not
  // level, a distorted model).
  double max_disagreement_sigmas = 3.0;

  bool IsValid(std::string* error) const;
};

struct GravityEstimate {
  bool success = false;
  std::string source;  // "flight_plane", "gps_vertical" or "gimbal"
  std::string reason;  // why not usable (also set, with success, for nothing)
  Eigen::Vector3d up_model = Eigen::Vector3d::Zero();  // unit, model frame
  double sigma_deg = 0.0;                              // standard error of the direction
  int num_cameras = 0;                                 // used (inliers)
  // gps_vertical: rms of the vertical residuals (m); gimbal: rms angle of the
  // photos' gravity directions about their mean (deg); flight_plane: rms
  // distance of the centres from their plane over the height above ground.
  double rms_residual = 0.0;
};

// `model_centers[i]` and `lat_lon_alt[i]` (degrees, metres of any consistent
// datum) of camera i; `altitude_drift_m` is how far the altitudes may drift
// over the flight (GravityOptions::gnss_altitude_drift_m or
// baro_altitude_drift_m; 0 = independent noise only);
// `vertical_per_horizontal` the least ratio of the heights' scatter to the
// positions' (GravityOptions::gnss_vertical_per_horizontal for GNSS heights,
// 0 for barometric ones: the heights' residual alone).
GravityEstimate GravityFromGps(const std::vector<Eigen::Vector3d>& model_centers,
                               const std::vector<Eigen::Vector3d>& lat_lon_alt,
                               double altitude_drift_m, const GravityOptions& options = {},
                               double vertical_per_horizontal = 0.0);

// The plane of the camera centres (model frame) as the horizontal, for a
// flight held at one altitude; `ground_plane` (normal towards the cameras)
// gives the height above ground the tests are relative to and the side up is on.
GravityEstimate GravityFromFlightPlane(const std::vector<Eigen::Vector3d>& model_centers,
                                       const Eigen::Vector4d& ground_plane,
                                       const GravityOptions& options = {});

// `cam_from_model[i]` of every registered photo, with its gimbal pitch and
// roll when the photo carries them (DJI's convention, core/gimbal.h, which
// turns them into gravity in the camera). `num_photos` is the number of registered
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
  // The cues combined, joined by '+' ("flight_plane+gps_vertical"), or
  // "ground_normal".
  std::string up_source;
  std::vector<std::string> up_sources;
  Eigen::Vector3d up_model = Eigen::Vector3d::Zero();
  // One-sigma angle between up_model and gravity (deg): the combined cues'
  // (widened when they disagree), or ground_normal_sigma_deg.
  double tilt_sigma_deg = 0.0;
  Sim3 leveled_from_model;
  // The ground plane in the levelled frame: its slope against the levelled
  // +Z and the direction (levelled X, Y; unit) in which it falls.
  double ground_slope_deg = 0.0;
  Eigen::Vector2d ground_downhill_leveled = Eigen::Vector2d::Zero();
  // Every cue estimated (used or not), and each one's angle from up_model.
  std::vector<GravityEstimate> cues;
  std::vector<double> cue_angle_from_up_deg;
  // Largest angle between two cues that were combined, else -1; and whether
  // any two of them disagree beyond max_disagreement_sigmas.
  double gravity_disagreement_deg = -1.0;
  bool cues_disagree = false;
  std::vector<std::string> warnings;
};

// Combines the successful cues (kAuto; the ground normal when there are none,
// or always for kGroundNormal) and builds leveled_from_model with the ground
// plane through Z = 0 at its inlier centroid. `ground` must be a successful fit.
LevelingReport ChooseLeveling(const GroundPlaneReport& ground,
                              const std::vector<Eigen::Vector3d>& ground_inlier_points,
                              const std::vector<GravityEstimate>& cues, LevelUp mode,
                              const GravityOptions& options = {});

Json JsonFromGravityOptions(const GravityOptions& options);
Json JsonFromGravityEstimate(const GravityEstimate& g);
Json JsonFromLevelingReport(const LevelingReport& report);

}  // namespace geoalign
