#pragma once
// `geoalign synth`: a synthetic survey with known truth. Generates the world
// at a real place, flies a drone over it, and writes
//   OUT/images/*.jpg   photos with EXIF (Make, Model, focal, size; GPS unless --gps none)
//   OUT/satellite.tif  a GeoTIFF in the site's UTM CRS, several times wider than the flight,
//                      "another day": other sun, colour, season, blur, changed buildings, JPEG
//                      noise
//   OUT/truth.json     every camera's true pose, the camera, CRS, origin, vertical datum,
//                      the satellite's geotransform; fields: generator, seed, crs {epsg, utm_zone,
//                      north}, origin {lat, lon, height_m, easting, northing}, world_frame,
//                      vertical_datum {heights, ground_height_at_origin_m, exif_gps_altitude},
//                      ground_plane_world [nx, ny, nz, d], camera {model, width, height, params
//                      (COLMAP convention), focal_length_mm, focal_length_35mm, sensor_width_mm},
//                      flight {pattern, num_images, altitude_m, half_extent_m, center_world},
//                      gps {mode, noise_m, vertical_noise_m}, images [{name, cam_from_world (3x4,
//                      world frame), center_world, center_crs [E, N, h], lat, lon, height_m,
//                      height_above_ground_m, yaw_deg (compass), grid_yaw_deg, tilt_deg,
//                      exif_gps {lat, lon, alt_m, error_m} | null}], satellite {path, epsg, width,
//                      height, gsd_m, geo_transform (GDAL, pixel corners), off_nadir_deg,
//                      buildings_removed, buildings_added}, world {half_extent_m, num_buildings,
//                      num_trees, num_ponds, texture}
//   OUT/synth_options.json  the effective options
//   OUT/splats_world.ply    with splat_spacing_m > 0: the world as splats (frame "world",
//                           synth/splats.h)
//
// World frame: x = easting - origin easting, y = northing - origin northing
// (UTM grid metres of the site's zone), z = ellipsoidal height - origin height.

#include <cstdint>
#include <string>
#include <vector>

#include "core/json_io.h"
#include "core/progress.h"
#include "synth/flight.h"
#include "synth/world.h"

namespace geoalign {

struct SynthSurveyOptions {
  std::string out_dir;
  uint64_t seed = 1;
  // The site: the world's origin (z = 0 is the ground there).
  double lat_deg = 38.9850;
  double lon_deg = -107.8860;
  double origin_height_m = 2400.0;  // ellipsoidal height of the ground at the origin
  SynthCameraOptions camera;
  FlightOptions flight;
  std::string make = "geoalign";
  std::string model = "SynthCam";
  // GPS in EXIF: "noisy" (true centre + Gaussian noise) or "none".
  std::string gps = "noisy";
  double gps_noise_m = 2.0;           // horizontal sigma per axis
  double gps_vertical_noise_m = 3.0;  // vertical sigma
  // DJI XMP in the photos: "none" or "dji" (barometric RelativeAltitude with
  // a drift like gps_altitude_drift_m's of `baro_drift_m`, gimbal angles
  // with a per-photo noise and a per-flight calibration bias, both sigma).
  std::string xmp = "none";
  double baro_drift_m = 0.3;
  double gimbal_noise_deg = 0.3;
  double gimbal_bias_deg = 0.2;
  // GPS altitudes drift along the flight (a random walk from photo to photo
  // whose spread over the flight is about this, m; 0 = independent noise only).
  double gps_altitude_drift_m = 0.0;
  // Satellite image.
  double satellite_gsd_m = 0.5;
  double satellite_extent_factor = 3.0;  // side = factor x the flight's footprint side
  int satellite_buildings_removed = 3;
  int satellite_buildings_added = 3;
  double satellite_off_nadir_deg = 4.0;
  int satellite_jpeg_quality = 45;
  // World.
  double relief_m = 10.0;
  double slope_percent = 0.0;      // regional slope (SynthWorldOptions)
  double slope_azimuth_deg = 0.0;  // compass bearing the ground falls towards
  double building_density = 1.0;
  double tree_density = 1.0;
  int num_ponds = 2;
  std::string texture_path;  // drape this georeferenced raster instead of the procedural ground
  // Photos.
  int photo_samples_per_axis = 2;
  int jpeg_quality = 92;
  double photo_noise_sigma = 1.5;
  // OUT/splats_world.ply: the world as 3D Gaussian splats on a grid of this
  // step (m) over the flight's footprint (synth/splats.h); 0 = none.
  double splat_spacing_m = 0.0;
  int num_threads = 0;

  bool IsValid(std::string* error) const;
};

// Reads the fields present in `json` (a samples/NAME.json preset) into `options`;
// throws std::invalid_argument naming a bad or unknown field.
void ApplySynthOptionsJson(const Json& json, SynthSurveyOptions* options);
Json SynthOptionsToJson(const SynthSurveyOptions& options);
// Finds preset NAME.json (or accepts a path to a .json file) in, in order:
// $GEOALIGN_PRESETS_DIR when set; <prefix>/share/geoalign/presets, prefix =
// the parent of the folder holding the executable (what `cmake --install`
// and the .deb install); the source tree's samples/ (GEOALIGN_SOURCE_DIR,
// for a build tree). Throws BadInput naming the preset and the folders tried.
std::string FindSynthPreset(const std::string& name_or_path);

struct SynthSurveyReport {
  std::string out_dir;
  int num_images = 0;
  std::vector<std::string> image_paths;
  std::string satellite_path;
  std::string truth_path;
  std::string splats_path;  // empty without splats
  int num_splats = 0;
  int epsg = 0;
  double flight_half_extent_m = 0;
  double satellite_gsd_m = 0;
  int satellite_width = 0, satellite_height = 0;
  double time_world_s = 0, time_photos_s = 0, time_satellite_s = 0, time_total_s = 0;
};

// Generates the survey; throws Error (bad options: usage; unwritable output or
// unreadable texture: bad input).
SynthSurveyReport GenerateSynthSurvey(const SynthSurveyOptions& options,
                                      const ProgressCallback& progress = {});

}  // namespace geoalign
