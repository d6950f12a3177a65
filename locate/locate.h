#pragma once
// `geoalign locate`: every photo localised on its own against a georeferenced
// raster, without structure from motion (contract.md).
//
// Per photo, in capture-time order (EXIF DateTimeOriginal; the file name
// breaks ties and orders photos without one):
//  1. metadata (reconstruct/exif.h): GPS, focal length, DJI XMP gimbal angles
//     and RelativeAltitude;
//  2. the stabilised nadir view (locate/stabilised_view.h) from the attitude
//     (XMP gimbal, else the --pitch/--roll flags, else nadir assumed);
//  3. the hints of register/: scale from the height above ground and the
//     focal length, heading from the yaw, the prior window (the photo's own
//     GPS or, when its window is smaller, the anchors around the photo in
//     capture order; else the last trusted fix of the sequence, the window
//     growing with the time since; else the area prior; else none);
//  4. Register() with its gate: a photo it is not sure of is "rejected";
//  5. the camera position: the view's nadir point on the satellite, its
//     ground height from the DEM (or the ground plane), the camera's height
//     above it from the registered scale (ground metres per view pixel x focal).
//  6. the track: a robust smoother over the fixes in capture time; a fix
//     inconsistent with its neighbours is "rejected" (locate/track_smoothing.h).
// A photo that cannot be read is "failed" and the rest go on.

#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "core/image.h"
#include "core/progress.h"
#include "georef/dem.h"
#include "georef/raster.h"
#include "locate/options.h"
#include "register/register.h"

namespace geoalign {

struct LocatedPhoto {
  std::string name;  // file name as in the folder
  std::string path;
  std::string status = "failed";  // "ok", "rejected", "failed"
  std::string reason;
  std::string capture_time;  // EXIF DateTimeOriginal ("" when none)
  std::optional<double> capture_time_s;
  int width = 0, height = 0;

  // What the photo's metadata (or the options) gave, and where from.
  std::string camera_source;    // "exif focal", "options"
  std::string attitude_source;  // "xmp gimbal", "options", "assumed nadir"
  double tilt_deg = 0;          // from nadir, forward (pitch + 90)
  double input_roll_deg = 0;
  std::optional<double> yaw_hint_deg;   // compass
  std::string yaw_source;               // "xmp gimbal", "xmp flight", "anchors", ""
  double yaw_hint_spread_deg = 0;       // the anchors' disagreement (widens the tolerance)
  std::optional<double> height_hint_m;  // camera above ground, before registration
  // "options", "xmp relative altitude", "anchors", "gps - dem", "gps - ground height"
  std::string height_source;
  std::optional<LatLon> gps;
  std::optional<double> gps_altitude_m;

  // The prior window.
  std::string prior_source = "none";  // "gps", "anchors", "sequence", "area", "none"
  std::optional<LatLon> prior;
  double prior_radius_m = 0;

  RegistrationReport registration;
  double satellite_gsd_m = 0;  // ground metres per satellite pixel at the fix
  ImageU8 thumbnail;           // the registration overlay (small; empty when none)

  // The fix (status "ok").
  double lat = 0, lon = 0;
  // Ellipsoidal: the ground under the fix plus the registered height; without
  // a ground reference (DEM, ground height, RelativeAltitude) the GPS height.
  std::optional<double> alt_m;
  double yaw_deg = 0;  // compass bearing of the image top
  double pitch_deg = -90, roll_deg = 0;
  double sigma_m = 0;
  std::string sigma_source;
  double confidence = 0;
  std::optional<double> prior_shift_m;
  std::optional<double> ground_height_m;                   // ellipsoidal, under the camera
  std::optional<double> height_above_ground_m;             // from the registered scale
  Eigen::Vector2d satellite_px = Eigen::Vector2d::Zero();  // the ground fix's nadir point
  std::string pose_method;                                 // "resection" or "ground plane"
  // Distance (m) from the smoothed capture-time track (locate/track_smoothing.h),
  // for the fixes it checked (a flagged one is "rejected").
  std::optional<double> track_residual_m;
  int resection_inliers = 0;
  double resection_rms_px = 0;  // view pixels

  std::map<std::string, double> timings_s;
  bool ok() const { return status == "ok"; }
};

struct LocateReport {
  std::vector<LocatedPhoto> photos;  // capture order
  int num_ok = 0, num_rejected = 0, num_failed = 0;
  int num_track_checked = 0, num_track_flagged = 0;  // the track smoothing's
  // E.g. some photos' GPS outside the raster (georef/gps_coverage.h).
  std::vector<std::string> warnings;
  double time_s = 0;
};

// A photo fixed by other means (`run`'s georeferenced SfM cameras): it is not
// located again; its fix seeds the prior window, the heading and the height
// of the photos next to it in capture order (LocateOptions anchor_radius_m).
struct AnchorFix {
  std::filesystem::path path;  // the photo (its capture time is read from it)
  LatLon position;
  std::optional<double> alt_m;  // camera centre, ellipsoidal
  std::optional<double> yaw_deg;
};

// The photos of a folder (jpg, jpeg, png, tif, tiff; any case), by name.
// Throws BadInput naming the folder when it is missing or has none.
std::vector<std::filesystem::path> ListPhotos(const std::filesystem::path& dir);

// The photos' EXIF GPS against the raster, before anything is located
// (georef/gps_coverage.h): throws BadInput naming the raster when it does not
// cover the photos' area; returns a warning (empty when none) when some lie
// outside it. Photos without GPS are not counted.
std::string CheckRasterCoversPhotos(const std::vector<std::filesystem::path>& photos,
                                    const GeoRaster& satellite);

// Locates `photos`. `dem` may be null. `anchors` (may be empty) are the
// photos of the same sequence already fixed. Throws UsageError for invalid
// options; never for one bad photo (its row is "failed"). Throws Interrupted
// between photos after SIGINT/SIGTERM (core/cancel.h).
LocateReport LocatePhotos(const std::vector<std::filesystem::path>& photos,
                          const GeoRaster& satellite, const DemRaster* dem,
                          const LocateOptions& options, const ProgressCallback& progress = {},
                          const std::vector<AnchorFix>& anchors = {});

}  // namespace geoalign
