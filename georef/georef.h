#pragma once
// From a registration to a georeference: crs_from_model.
//
// Frames (docs/workspace.md), each factor named after them:
//   model         COLMAP's SfM frame, arbitrary scale
//   leveled       level.json `leveled_from_model`: ground at Z = 0, +Z up
//   render pixel  nadir.json `model_from_pixel` (2x3; its "model" is the
//                 leveled frame): pixel (j, i), y down; leveled +X = image
//                 right, +Y = image top
//   satellite px  REG.json `satellite_from_query` (2x3, query = render pixel)
//   raster crs    the satellite raster's CRS (GeoRaster::CrsFromPixel)
//   wgs84         latitude, longitude, ellipsoidal height
//   enu           local East-North-Up metres at `origin` (LocalEnu)
//   output crs    `epsg` (default: the site's UTM zone), x/y easting/northing,
//                 z = ellipsoidal height
//
// The 2D chain leveled -> render px -> satellite px -> raster crs -> wgs84 ->
// enu is evaluated exactly (PROJ, GeographicLib) on a grid over the render
// and fitted by one 2D similarity; it lifts to enu_from_leveled = Sim3(s,
// Rz(yaw), (tx, ty, 0)) with the ENU origin at the ground height (the
// vertical reference), so leveled Z = 0 is the ground. crs_from_model is the
// least-squares Sim3 of the exact enu -> output-crs map over the model's
// volume (its residual is reported); latitude/longitude outputs go through
// enu_from_model and LocalEnu, not through crs_from_model.

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/json_io.h"
#include "core/nadir_view.h"
#include "core/transforms.h"
#include "georef/dem.h"
#include "georef/dem_tilt.h"
#include "georef/geodesy.h"
#include "georef/nadir_spread.h"
#include "georef/raster.h"

namespace geoalign {

// REG.json (contract.md), the fields georef uses, and the whole document.
struct RegistrationSummary {
  std::string status;  // "ok" or "rejected"
  std::string reason;
  Eigen::Matrix<double, 2, 3> satellite_from_query = Eigen::Matrix<double, 2, 3>::Zero();
  double scale = 0, rotation_deg = 0, inlier_ratio = 0, confidence = 0, residual_px = 0;
  int num_matches = 0, num_inliers = 0;
  // REG.json `uncertainty` (the refinement's covariance), when present: the
  // query centre's 1-sigma error in satellite pixels (per axis), the
  // relative sigma of the scale and the sigma of the rotation.
  std::optional<double> center_sigma_px, scale_sigma_rel, rotation_sigma_deg;
  std::string uncertainty_method;
  Json json;  // the file as read
};

// The GPS prior of the reconstruction (reconstruct.json `gps_prior`, read by
// reconstruct/'s ReadGpsPriorJson; the pipeline passes it in), when the
// photos carry GPS.
struct GpsPrior {
  Sim3 enu_from_leveled;
  double origin_lat = 0, origin_lon = 0, origin_h = 0;
  std::string height_datum;
  // Inlier cameras' mean levelled centre and mean ENU position (when recorded).
  std::optional<Eigen::Vector3d> camera_mean_leveled, camera_mean_enu;
  double scale_sigma_rel = 0;  // of the GPS fit's scale (0: unknown)
};

// REG.json: throws BadInput (exit 3) naming the file for an unreadable,
// malformed or inconsistent file.
RegistrationSummary ReadRegistrationJson(const std::string& path);

struct GeorefOptions {
  // Output CRS (a projected CRS in metres); 0 = the site's UTM zone.
  int output_epsg = 0;
  // Ellipsoidal height (m) of the leveled ground Z = 0; overrides a DEM and GPS heights.
  std::optional<double> ground_height_m;
  // With a DEM: the least share of the render's sample grid it must cover.
  double min_dem_coverage = 0.25;
  // Grid (per side) over the render on which the exact chain is sampled.
  int grid_samples = 9;
  // Warn when the exact chain departs from a similarity by more than this (m RMS).
  // (EPSG:3857 is not conformal on the ellipsoid: about 0.1% of the extent.)
  double max_fit_residual_m = 0.1;
  // With a DEM and the model's ground points: the DEM as a gravity cue (the
  // model's ground fitted to it; the levelling corrected by the weighed tilt).
  DemTiltOptions dem_tilt;
  // The cameras' leans as a measurement of their spread (georef/nadir_spread.h).
  NadirSpreadOptions nadir_spread;
  // The registration's error that no count of inliers averages away (the
  // render is not the satellite: resampling, relief, season), in satellite
  // pixels (radial RMS), added in quadrature to its covariance. The bench's
  // 17 flights (docs/benchmarks.md) put the centre 0.06-0.64 px from the
  // truth, RMS 0.30 px, where the covariance claimed 0.03-0.13 px. The scale's
  // and the rotation's sigmas get the same floor at the footprint's RMS radius.
  double registration_floor_px = 0.3;
  bool IsValid(std::string* error) const;
};

// What georef works from, as typed values: the pipeline reads the workspace
// files through their owners' readers (level.json: reconstruct/, nadir.json:
// core/nadir_view.h, REG.json: above, the GPS prior: reconstruct/).
struct GeorefInputs {
  Sim3 leveled_from_model;  // level.json
  // level.json `leveling.tilt_sigma_deg` and `up_source`: how far the
  // levelled +Z may be from gravity (one sigma), and from what; unknown for
  // a level.json written before error bars.
  std::optional<double> tilt_sigma_deg;
  std::string tilt_source;
  NadirView nadir;  // nadir.json: the render's view of the leveled model
  RegistrationSummary registration;
  std::optional<GpsPrior> gps_prior;
  // The vertical reference from a DEM (`--dem`), when given.
  std::shared_ptr<const DemRaster> dem;
  // The model's points in the leveled frame (model_leveled/points3D): with a
  // DEM, its gravity cue fits their ground to it (empty: no cue).
  std::vector<Eigen::Vector3d> points_leveled;
  // reconstruct.json `distortion.camera_spread_sigma_rel`: how well the
  // flight fixes the cameras' spread over the ground (the radial distortion
  // trades off against it on near-nadir flights); unknown for older models.
  std::optional<double> camera_spread_sigma_rel;
  // reconstruct.json `distortion.spread_per_k1` and `dome_per_k1` (1 / model
  // unit): with a DEM, the dome of the model's ground against it measures
  // the k1 error, and so the spread's (0: not profiled).
  double spread_per_k1 = 0;
  double dome_per_k1 = 0;
  // The mean of the model's camera centres (leveled frame), when known: the
  // centre of the spread's correction without GPS.
  std::optional<Eigen::Vector2d> cameras_mean_leveled;
  // The model's photos in the leveled frame (model_leveled/images): their
  // leans measure the spread (georef/nadir_spread.h; empty: not measured).
  std::vector<LeaningCamera> cameras_leveled;
};

// The georeference's error budget, combined per point into a 1-sigma
// horizontal error (the radial RMS, "DRMS": about 98% of errors are within
// twice it for a Gaussian):
//   registration  where the render's centre lands on the satellite
//   scale, rotation  the registration's, growing with the distance from the centre
//   tilt          the levelling's angle from gravity: a camera h metres above
//                 the ground it was registered on moves h x tilt.
//   spread        the cameras' spread over the ground (reconstruct/distortion.h):
//                 a camera moves by that fraction of its distance from the centre.
struct GeorefUncertainty {
  double registration_sigma_m = 0;  // the floor included
  double registration_floor_m = 0;  // GeorefOptions::registration_floor_px on the ground
  std::string registration_method;  // "covariance" (REG.json) or "inlier_residuals"
  double scale_sigma_rel = 0, rotation_sigma_deg = 0;
  double tilt_sigma_deg = 0;
  std::string tilt_source;  // level.json up_source; "unknown" when not recorded
  bool tilt_known = false;
  // The cameras' spread over the ground (reconstruct/distortion.h): the lens
  // profile's sigma (prior), the GPS fit's measurement of the error, the
  // weighed error taken out of the cameras (their levelled XY pulled by
  // 1 / (1 + correction) about the centre) and what sigma is left.
  double camera_spread_sigma_rel = 0;
  double camera_spread_prior_sigma_rel = 0;
  std::optional<double> camera_spread_gps_rel;
  // With a DEM: the spread's error its dome implies, and that one sigma.
  std::optional<double> camera_spread_dem_rel;
  double camera_spread_dem_sigma_rel = 0;
  // From the photos' leans (georef/nadir_spread.h), and that one sigma.
  std::optional<double> camera_spread_nadir_rel;
  double camera_spread_nadir_sigma_rel = 0;
  double camera_spread_correction_rel = 0;
  Eigen::Vector2d camera_spread_center_leveled = Eigen::Vector2d::Zero();
  // Levelled XY of the render's centre (where the registration is pinned).
  Eigen::Vector2d center_leveled = Eigen::Vector2d::Zero();

  // A camera centre of the levelled frame, `m_per_unit` metres per levelled unit.
  double CameraSigmaM(const Eigen::Vector3d& leveled, double m_per_unit) const;
};

struct GeorefResult {
  // level.json's (the frame of model_leveled/ and nadir.json); a DEM tilt
  // correction is in enu_from_leveled and crs_from_model.
  Sim3 leveled_from_model;
  Sim3 enu_from_leveled;
  Sim3 enu_from_model;
  Sim3 crs_from_model;  // in `epsg`
  int epsg = 0;
  std::string crs_name;
  // Local ENU origin: the render centre on the ground.
  double origin_lat = 0, origin_lon = 0, origin_h = 0;
  // "ground_height" (given), "dem" (the median DEM height under the render),
  // "gps" (reconstruct.json gps_prior) or "none" (0, warned), in that order.
  std::string vertical_reference = "none";
  std::string vertical_datum = "WGS84 ellipsoid";
  double ground_height_m = 0;
  // With a DEM: its file, the samples of the render's grid it covered, and the
  // spread (10th to 90th percentile) of the ground heights under the render.
  std::string dem_path;
  int dem_samples = 0;
  double dem_height_p10_m = 0, dem_height_p90_m = 0;
  // The DEM's gravity cue (status "unused" without a DEM or points).
  DemTiltReport dem_tilt;
  // The photos' leans as a measurement of the cameras' spread.
  NadirSpreadReport nadir_spread;
  double scale_m_per_unit = 0;        // ENU metres per leveled-model unit
  double ground_gsd_m = 0;            // ground metres per render pixel
  double render_yaw_deg = 0;          // compass bearing of the render's top edge (leveled +Y)
  double satellite_ground_gsd_m = 0;  // ground metres per satellite pixel at the centre
  double enu_fit_residual_m = 0;      // RMS of the 2D similarity fit of the exact chain
  double crs_fit_residual_m = 0;      // RMS of the Sim3 fit of enu -> output crs
  // Subtracted from output-crs coordinates in model_geo.ply (`comment offset X Y Z`).
  Eigen::Vector3d crs_offset = Eigen::Vector3d::Zero();
  Json registration;  // summary of REG.json + satellite raster
  GeorefUncertainty uncertainty;
  std::vector<std::string> warnings;

  LocalEnu Enu() const { return LocalEnu(origin_lat, origin_lon, origin_h); }
  // Exact (not through the fitted crs_from_model): (lat, lon, h).
  Eigen::Vector3d Wgs84FromModel(const Eigen::Vector3d& model) const;
};

// Throws NoAnswer (exit 4) for a rejected registration, std::invalid_argument
// for inconsistent inputs, Error(kUsage) for invalid options or a geographic
// output EPSG.
GeorefResult ComputeGeoref(const GeorefInputs& inputs, const GeoRaster& satellite,
                           const GeorefOptions& options = {});

// The exact map model -> output CRS (x, y, ellipsoidal height) through ENU,
// WGS84 and PROJ, for many points at once (the fitted crs_from_model is within
// crs_fit_residual_m horizontally).
std::vector<Eigen::Vector3d> ExactCrsFromModel(const GeorefResult& georef,
                                               const std::vector<Eigen::Vector3d>& model_points);

Json JsonFromGeorefOptions(const GeorefOptions& options);

// georef.json (contract.md); `options`, when given, is written as "options"
// (the effective options beside the output).
Json GeorefJsonFromResult(const GeorefResult& g);
GeorefResult GeorefResultFromJson(const Json& j);  // throws std::invalid_argument
void WriteGeorefJson(const std::string& path, const GeorefResult& result,
                     const Json& options = Json());
GeorefResult ReadGeorefJson(const std::string& path);  // BadInput naming the file

}  // namespace geoalign
