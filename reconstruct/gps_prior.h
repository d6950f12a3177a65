#pragma once
// A coarse prior from the photos' EXIF GPS: a robust Sim3 from the levelled
// model to a local East-North-Up frame, fitted on camera centres (core's
// Umeyama inside core's RANSAC). It gives the metric scale, a rough heading
// and position for registration; it is never the final answer.
//
// The geodesy is the exact WGS84 ellipsoid conversion (geodetic -> ECEF ->
// local ENU tangent plane), a few lines, so that reconstruct/ does not need
// georef/ (GeographicLib); georef/ owns map projections and the final frame.

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/json_io.h"
#include "core/transforms.h"

namespace geoalign {

// WGS84 geodetic (degrees, metres above the ellipsoid) to ECEF metres.
Eigen::Vector3d EcefFromLla(double lat_deg, double lon_deg, double h_m);
// ECEF to local ENU at an origin (lat, lon, h): the rotation and translation.
Rigid3 EnuFromEcef(double origin_lat_deg, double origin_lon_deg, double origin_h_m);

struct GpsPriorOptions {
  // RANSAC inlier threshold on camera centres' horizontal positions, metres
  // (consumer GPS: a few m).
  double inlier_threshold_m = 5.0;
  // Then the inliers are re-chosen within this many of the residuals' own
  // robust sigmas when that is wider (core RansacInliersByNoise): a threshold
  // near the GPS's noise drops honest fixes and biases the scale. 0: off.
  double noise_sigmas = 3.5;
  // At least this many cameras with GPS, and this share of them as inliers.
  int min_num_cameras = 3;
  double min_inlier_fraction = 0.5;
  // Refuse a flight whose GPS positions span less than this (m): scale and
  // heading are meaningless over a few metres of GPS noise.
  double min_extent_m = 10.0;
  bool IsValid(std::string* error) const;
};

struct GpsPriorReport {
  bool success = false;
  std::string reason;
  Sim3 enu_from_leveled;
  double origin_lat_deg = 0.0, origin_lon_deg = 0.0, origin_h_m = 0.0;
  int num_cameras = 0;  // with GPS
  int num_inliers = 0;
  double inlier_threshold_m = 0.0;  // the threshold the inliers were finally chosen by
  // Horizontal residuals of the inliers (the heights are fitted by their median).
  double rms_residual_m = 0.0, median_residual_m = 0.0, max_residual_m = 0.0;
  double scale = 0.0;  // metres per levelled-model unit
  // The scale's least-squares sigma (relative) for independent horizontal
  // errors; 0 when unknown (older files, fewer than three inliers).
  double scale_sigma_rel = 0.0;
  double heading_deg = 0.0;  // compass bearing (clockwise from north) of levelled +Y
  double tilt_deg = 0.0;     // diagnostic: levelled +Z vs ENU up in an unconstrained Sim3 fit
                             // (the prior itself rotates about the vertical only)
  double extent_m = 0.0;     // horizontal spread of the GPS positions
  std::vector<double> residuals_m;  // horizontal, per camera (all, in input order)
  // Means over the inlier cameras whose height fits within the threshold:
  // their levelled centres and their ENU positions; georef/ puts the ground
  // at mean_enu.z - scale * mean_leveled.z with the registration's (better)
  // scale.
  Eigen::Vector3d camera_mean_leveled = Eigen::Vector3d::Zero();
  Eigen::Vector3d camera_mean_enu = Eigen::Vector3d::Zero();
  bool has_camera_means = true;  // false when read from a file that has none
  // What the heights of the ENU origin are over (reconstruct.json
  // enu_origin.height_datum; reconstruct puts its altitude source here).
  std::string height_datum = "EXIF GPSAltitude (nominally above sea level)";
};

// `leveled_centers[i]` and `lat/lon/alt` of camera i. Altitudes may be of any
// consistent datum (a constant offset is absorbed by the translation).
GpsPriorReport FitGpsPrior(const std::vector<Eigen::Vector3d>& leveled_centers,
                           const std::vector<Eigen::Vector3d>& lat_lon_alt,
                           const GpsPriorOptions& options = {});

// reconstruct.json's `gps_prior` block, and its one reader: the report as
// written (per-camera residuals are not written). nullopt when the block is
// null or absent, or the fit failed (status != "ok"); throws
// std::invalid_argument for a malformed block (enu_from_leveled, enu_origin
// and heading_deg are required).
Json JsonFromGpsPriorReport(const GpsPriorReport& report);
std::optional<GpsPriorReport> GpsPriorReportFromJson(const Json& gps_prior);
// Reads the block of WS/reconstruct.json; BadInput naming the file when it
// is unreadable or the block malformed.
std::optional<GpsPriorReport> ReadGpsPriorJson(const std::string& reconstruct_json_path);

}  // namespace geoalign
