#pragma once
// The options of `geoalign locate` (locate/locate.h), with
// `bool IsValid(std::string* error) const` (core/options.h).

#include <optional>
#include <string>
#include <vector>

#include "register/options.h"
#include "register/satellite_index.h"

namespace geoalign {

// The track's consistency check (locate/track_smoothing.h).
struct TrackSmoothingOptions {
  bool enabled = true;
  int min_fixes = 4;              // fewer trusted fixes with a capture time: nothing is checked
  double accel_sigma_m_s2 = 2.0;  // the constant-velocity prior's 1-sigma change of velocity
  double flag_sigmas = 4.0;       // a fix this many of its sigma_m from the smoothed track ...
  double flag_min_m = 8.0;        // ... and at least this far is inconsistent
  bool IsValid(std::string* error) const;
};

struct LocateOptions {
  // Where the prepared satellite is kept across runs (empty dir: memory only).
  IndexCacheOptions index_cache;
  // The stabilised nadir view is made at most this large (longer side, pixels).
  int working_px = 1024;

  // Attitude for photos whose metadata has none: DJI gimbal convention,
  // core/gimbal.h (pitch -90 = straight down; roll positive = the camera's
  // right side down, near nadir the optical axis towards the image's left).
  // Unset: nadir assumed (and said in locate.json).
  std::optional<double> pitch_deg;
  std::optional<double> roll_deg;
  // 1-sigma of the attitude: from metadata or the flags, and when assumed.
  double attitude_sigma_deg = 1.0;
  double assumed_attitude_sigma_deg = 2.0;

  // Camera: a COLMAP model name and its parameters for the photos' size
  // (lens distortion removed); empty = a pinhole from the EXIF focal length.
  std::string camera_model;
  std::vector<double> camera_params;
  // The size the camera above was calibrated for (e.g. `run`'s COLMAP
  // camera): photos of another size use their EXIF focal. 0 = every photo.
  int camera_width = 0, camera_height = 0;

  // Height of the camera above the ground (metres) for every photo; unset:
  // XMP RelativeAltitude, else GPS altitude minus the DEM or --ground-height,
  // else the scale is searched.
  std::optional<double> altitude_m;
  // Ellipsoidal height of the ground plane (metres) when there is no DEM;
  // unset: what GPS altitude minus RelativeAltitude implies.
  std::optional<double> ground_height_m;
  // Relative tolerance of the scale hint the height gives.
  double scale_tolerance = 0.25;
  // Tolerance of the heading hint the yaw metadata gives (degrees).
  double yaw_tolerance_deg = 15.0;

  // Priors. The photo's own EXIF GPS within gps_radius_m (the noise model:
  // about 3 sigma of a consumer receiver), unless use_gps_prior is false.
  bool use_gps_prior = true;
  double gps_radius_m = 30.0;
  // The area prior of the whole set (lat, lon, radius); unset = none.
  std::optional<double> prior_lat, prior_lon;
  double prior_radius_m = 300.0;
  // The sequence prior (photos without their own): the last trusted fix,
  // within sequence_radius_m plus sequence_growth_m_per_s for every second
  // since it (capture times; sequence_interval_s per photo when a time is
  // missing), at most max_sequence_radius_m (then the area prior or none).
  double sequence_radius_m = 60.0;
  double sequence_growth_m_per_s = 8.0;
  double sequence_interval_s = 2.0;
  double max_sequence_radius_m = 600.0;
  // The anchors' prior (LocatePhotos `anchors`: photos fixed by other means,
  // e.g. run's georeferenced SfM cameras): the position interpolated in
  // capture time between the anchors before and after the photo (or the
  // nearer one alone), within anchor_radius_m plus anchor_growth_m_per_s for
  // every second to the nearer anchor. The photo's own GPS is used instead
  // when its window is smaller.
  double anchor_radius_m = 10.0;
  double anchor_growth_m_per_s = 4.0;
  // A fix further than this many window radii from its prior is not trusted.
  double max_prior_shift_ratio = 1.2;

  // The raster's own geometric error (its pixels, 1-sigma): a floor of
  // sigma_m that no number of matches removes (ortho errors, relief
  // displacement of what the DEM does not model).
  double satellite_sigma_px = 2.0;
  // Spatial resection (locate/pose.h RefineByResection): off by default (on
  // bench_locate's survey it gains 0.06 m of median error but loses 0.8 m at
  // p90 against the ground-plane fix: the bare DEM misses what the matches
  // lie on, and the raster is off-nadir), its RANSAC
  // threshold (view pixels), the points it needs, and how far (a share of the
  // height) it may move the ground-plane fix before it is not believed.
  bool resection = false;
  double resection_threshold_px = 3.0;
  int min_resection_points = 12;
  double max_resection_shift_ratio = 0.15;

  // A view whose grey levels spread less than this (standard deviation,
  // 0..255) is blank: rejected without a search (locate/stabilised_view.h).
  double min_texture_std = 2.0;

  TrackSmoothingOptions smoothing;
  RegisterOptions registration;

  bool IsValid(std::string* error) const;
};

}  // namespace geoalign
