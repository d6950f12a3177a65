#include "locate/locate.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <exception>

#include "core/cancel.h"
#include "core/error.h"
#include "core/options.h"
#include "core/timer.h"
#include "georef/geodesy.h"
#include "georef/gps_coverage.h"
#include "locate/anchors.h"
#include "locate/capture_info.h"
#include "locate/pose.h"
#include "locate/stabilised_view.h"
#include "locate/track_smoothing.h"
#include "reconstruct/exif.h"
#include "register/overlay.h"
#include "register/query_image.h"
#include "register/satellite_index.h"

namespace geoalign {
namespace fs = std::filesystem;
namespace {

constexpr int kThumbnailPx = 320;

bool IsPhotoExtension(std::string ext) {
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext == ".jpg" || ext == ".jpeg" || ext == ".png" || ext == ".tif" || ext == ".tiff";
}

// A photo before registration: its metadata and capture time.
struct PhotoInput {
  fs::path path;
  CaptureInfo capture;
  std::optional<ImageMetadata> metadata;
  std::string metadata_error;
};

// Capture-time order; the name breaks ties and places photos without a time
// (after those with one).
std::vector<PhotoInput> ReadInputsInCaptureOrder(const std::vector<fs::path>& photos) {
  std::vector<PhotoInput> inputs;
  for (const fs::path& p : photos) {
    ThrowIfInterrupted("reading the photos' metadata");
    PhotoInput in;
    in.path = p;
    in.capture = ReadCaptureInfo(p);
    in.metadata = ReadImageMetadata(p, &in.metadata_error);
    inputs.push_back(std::move(in));
  }
  std::stable_sort(inputs.begin(), inputs.end(), [](const PhotoInput& a, const PhotoInput& b) {
    return CapturedBefore({a.capture.time_s, a.path.filename().string()},
                          {b.capture.time_s, b.path.filename().string()});
  });
  return inputs;
}

// The camera model of a photo: the options' when given, else a pinhole from
// the EXIF focal length (focal plane resolution, else the 35 mm equivalent).
Camera CameraFor(const PhotoInput& in, const LocateOptions& options, int width, int height,
                 LocatedPhoto* out) {
  Camera camera;
  camera.width = width;
  camera.height = height;
  const bool size_matches = options.camera_width == 0 ||
                            (options.camera_width == width && options.camera_height == height);
  if (!options.camera_model.empty() && size_matches) {
    camera.model = CameraModelFromName(options.camera_model);
    camera.params = options.camera_params;
    out->camera_source = "options";
    return camera;
  }
  std::optional<double> focal;
  const ImageMetadata* m = in.metadata ? &*in.metadata : nullptr;
  if (m && m->focal_length_mm && in.capture.focal_plane_px_per_mm) {
    focal = *m->focal_length_mm * *in.capture.focal_plane_px_per_mm;
    out->camera_source = "exif focal (focal plane resolution)";
  } else if (m) {
    ImageMetadata sized = *m;
    sized.width = width;
    sized.height = height;
    focal = sized.FocalLengthPixels();
    out->camera_source = "exif focal (35 mm equivalent)";
  }
  if (!focal || !(*focal > 0)) {
    focal = 0.8 * std::max(width, height);  // a typical drone camera (about 80 degrees across)
    out->camera_source = "assumed (no focal length in EXIF)";
  }
  camera.model = CameraModelId::kSimplePinhole;
  camera.params = {*focal, 0.5 * width, 0.5 * height};
  return camera;
}

// Attitude, heading and height hints from the metadata and options.
void ReadAttitudeAndHeight(const PhotoInput& in, const DemRaster* dem, const LocateOptions& options,
                           LocatedPhoto* out) {
  const ImageMetadata* m = in.metadata ? &*in.metadata : nullptr;
  if (m && m->gimbal_pitch_deg) {
    out->tilt_deg = *m->gimbal_pitch_deg + 90.0;
    out->input_roll_deg = m->gimbal_roll_deg.value_or(0.0);
    out->attitude_source = "xmp gimbal";
  } else if (options.pitch_deg || options.roll_deg) {
    out->tilt_deg = options.pitch_deg.value_or(-90.0) + 90.0;
    out->input_roll_deg = options.roll_deg.value_or(0.0);
    out->attitude_source = "options";
  } else {
    out->attitude_source = "assumed nadir";
  }
  if (m && m->gimbal_yaw_deg) {
    out->yaw_hint_deg = WrapDegrees360(*m->gimbal_yaw_deg);
    out->yaw_source = "xmp gimbal";
  } else if (m && m->flight_yaw_deg) {
    out->yaw_hint_deg = WrapDegrees360(*m->flight_yaw_deg);
    out->yaw_source = "xmp flight";
  }
  if (m && m->gps) {
    out->gps = LatLon{m->gps->latitude_deg, m->gps->longitude_deg};
    out->gps_altitude_m = m->gps->altitude_m;
  }
  if (options.altitude_m) {
    out->height_hint_m = options.altitude_m;
    out->height_source = "options";
  } else if (m && m->relative_altitude_m && *m->relative_altitude_m > 0) {
    out->height_hint_m = m->relative_altitude_m;
    out->height_source = "xmp relative altitude";
  } else if (out->gps && out->gps_altitude_m && dem) {
    if (auto ground = dem->EllipsoidalHeightAt(out->gps->lat, out->gps->lon)) {
      out->height_hint_m = *out->gps_altitude_m - *ground;
      out->height_source = "gps - dem";
    }
  } else if (out->gps_altitude_m && options.ground_height_m) {
    out->height_hint_m = *out->gps_altitude_m - *options.ground_height_m;
    out->height_source = "gps - ground height";
  }
  if (out->height_hint_m && !(*out->height_hint_m > 1.0)) {
    out->height_hint_m.reset();  // below the ground: no usable hint
    out->height_source += " (not above the ground: ignored)";
  }
}

// The last trusted fix of the sequence.
struct SequenceState {
  std::optional<LatLon> fix;
  std::optional<double> time_s;
  int index = -1;
};

// Heading and height hints from the anchors, where the photo's metadata and
// the options give none (or only GPS heights, which the anchors beat).
void AddAnchorHints(const AnchorPrior& anchor, const DemRaster* dem, const LocateOptions& options,
                    LocatedPhoto* out) {
  if (!out->yaw_hint_deg && anchor.yaw_deg) {
    out->yaw_hint_deg = anchor.yaw_deg;
    out->yaw_hint_spread_deg = anchor.yaw_spread_deg;
    out->yaw_source = "anchors";
  }
  const bool weak_height = !out->height_hint_m || out->height_source == "gps - dem" ||
                           out->height_source == "gps - ground height";
  if (!weak_height || !anchor.alt_m) return;
  std::optional<double> ground = options.ground_height_m;
  if (dem) ground = dem->EllipsoidalHeightAt(anchor.position.lat, anchor.position.lon);
  if (ground && *anchor.alt_m - *ground > 1.0) {
    out->height_hint_m = *anchor.alt_m - *ground;
    out->height_source = "anchors";
  }
}

// The prior window: own GPS or the anchors (the smaller window), else the
// sequence, else the area prior.
void ChoosePrior(const LocateOptions& options, const SequenceState& seq, int index,
                 const std::optional<AnchorPrior>& anchor, LocatedPhoto* out) {
  const bool gps = options.use_gps_prior && out->gps;
  if (anchor && (!gps || anchor->radius_m < options.gps_radius_m)) {
    out->prior_source = "anchors";
    out->prior = anchor->position;
    out->prior_radius_m = anchor->radius_m;
    return;
  }
  if (gps) {
    out->prior_source = "gps";
    out->prior = out->gps;
    out->prior_radius_m = options.gps_radius_m;
    return;
  }
  const bool has_area = options.prior_lat && options.prior_lon;
  if (seq.fix) {
    const double dt = (seq.time_s && out->capture_time_s)
                          ? std::abs(*out->capture_time_s - *seq.time_s)
                          : (index - seq.index) * options.sequence_interval_s;
    const double radius = options.sequence_radius_m + options.sequence_growth_m_per_s * dt;
    if (radius <= options.max_sequence_radius_m && (!has_area || radius < options.prior_radius_m)) {
      out->prior_source = "sequence";
      out->prior = seq.fix;
      out->prior_radius_m = radius;
      return;
    }
  }
  if (has_area) {
    out->prior_source = "area";
    out->prior = LatLon{*options.prior_lat, *options.prior_lon};
    out->prior_radius_m = options.prior_radius_m;
  }
}

// The hints of register/ from the view and what the photo's metadata gave.
// Returns false (with out->reason) when the raster does not cover the prior.
bool BuildHints(const GeoRaster& satellite, const StabilisedView& view, LocatedPhoto* out,
                const LocateOptions& options, RegistrationHints* hints) {
  Eigen::Vector2d at(satellite.Width() / 2.0, satellite.Height() / 2.0);
  if (out->prior) {
    const Eigen::Vector2d px = satellite.PixelFromCrs(satellite.CrsFromWgs84(*out->prior));
    const bool inside = std::isfinite(px.x()) && std::isfinite(px.y()) && px.x() >= 0 &&
                        px.y() >= 0 && px.x() <= satellite.Width() - 1 &&
                        px.y() <= satellite.Height() - 1;
    if (!inside) {
      out->reason = "the raster does not cover the prior (" + out->prior_source + ")";
      return false;
    }
    at = px;
  }
  const double sat_gsd = satellite.GroundGsdAt(at);
  if (out->prior) {
    hints->prior_center_px = at;
    hints->prior_radius_px = out->prior_radius_m / sat_gsd;
  }
  if (out->height_hint_m) {
    hints->scale = (*out->height_hint_m / view.focal_px) / sat_gsd;
    hints->scale_tolerance = options.scale_tolerance;
  }
  if (out->yaw_hint_deg) {
    hints->rotation_deg = WrapDegrees360(-*out->yaw_hint_deg);
    hints->rotation_tolerance_deg = options.yaw_tolerance_deg + out->yaw_hint_spread_deg / 2;
  }
  return true;
}

// Steps 2-5 for one photo that could be read (its metadata and prior chosen).
void LocateOne(const PhotoInput& in, const QueryImage& q, const GeoRaster& satellite,
               const DemRaster* dem, const LocateOptions& options, SatelliteIndex* index,
               LocatedPhoto* out) {
  Stopwatch watch;
  const Camera camera = CameraFor(in, options, q.image.width, q.image.height, out);
  std::string error;
  if (!camera.IsValid(&error)) {
    out->status = "failed";
    out->reason = "camera: " + error;
    return;
  }
  const StabilisedView view =
      MakeStabilisedView(q.image, camera, out->tilt_deg, out->input_roll_deg, options.working_px);
  out->timings_s["view"] = watch.Seconds();
  const double texture = ViewTextureStd(view);
  if (texture < options.min_texture_std) {
    out->status = "rejected";
    out->reason = "the photo is blank: its grey levels spread " + std::to_string(texture) +
                  " (under " + std::to_string(options.min_texture_std) + "), nothing to register";
    return;
  }
  RegistrationHints hints;
  if (!BuildHints(satellite, view, out, options, &hints)) {
    out->status = "rejected";
    return;
  }
  watch.Restart();
  out->registration =
      Register(view.image, view.mask, satellite, hints, options.registration, nullptr, index);
  out->timings_s["register"] = watch.Seconds();
  const RegistrationReport& reg = out->registration;
  if (reg.num_inliers > 0) {
    out->thumbnail =
        RenderRegistrationOverlay(view.image, view.mask, satellite, reg.satellite_from_query,
                                  reg.inliers, reg.ok(), kThumbnailPx);
  }
  if (!reg.ok()) {
    out->status = "rejected";
    out->reason = "registration: " + reg.reason;
    return;
  }
  SolveFixOnGround(view, satellite, dem, options, out);
}

}  // namespace

std::vector<fs::path> ListPhotos(const fs::path& dir) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw BadInput(dir.string(), "not a folder");
  std::vector<fs::path> photos;
  for (const auto& entry : fs::directory_iterator(dir, ec)) {
    if (entry.is_regular_file() && IsPhotoExtension(entry.path().extension().string()))
      photos.push_back(entry.path());
  }
  if (ec) throw BadInput(dir.string(), "cannot list the folder: " + ec.message());
  if (photos.empty()) throw BadInput(dir.string(), "no photos (jpg, jpeg, png, tif) in the folder");
  std::sort(photos.begin(), photos.end());
  return photos;
}

std::string CheckRasterCoversPhotos(const std::vector<fs::path>& photos,
                                    const GeoRaster& satellite) {
  std::vector<GpsPosition> gps;
  for (const fs::path& p : photos) {
    ThrowIfInterrupted("reading the photos' GPS");
    std::string error;
    const std::optional<ImageMetadata> m = ReadImageMetadata(p, &error);
    if (!m || !m->gps) continue;
    gps.push_back({p.filename().string(), LatLon{m->gps->latitude_deg, m->gps->longitude_deg}});
  }
  return CheckRasterCoversGps(satellite, gps);
}

LocateReport LocatePhotos(const std::vector<fs::path>& photos, const GeoRaster& satellite,
                          const DemRaster* dem, const LocateOptions& options,
                          const ProgressCallback& progress, const std::vector<AnchorFix>& anchors) {
  ThrowIfInvalid(options, "locate options");
  Stopwatch total;
  LocateReport report;
  const std::vector<PhotoInput> inputs = ReadInputsInCaptureOrder(photos);
  const AnchorTimeline timeline(anchors);
  SatelliteIndex index(satellite, options.registration, options.index_cache);
  SequenceState seq;
  const int n = static_cast<int>(inputs.size());
  for (int i = 0; i < n; ++i) {
    // A safe point: nothing is written before every photo is done.
    ThrowIfInterrupted("before photo " + std::to_string(i + 1) + " of " + std::to_string(n));
    const PhotoInput& in = inputs[static_cast<size_t>(i)];
    Stopwatch watch;
    LocatedPhoto out;
    out.name = in.path.filename().string();
    out.path = in.path.string();
    out.capture_time = in.capture.datetime_original;
    out.capture_time_s = in.capture.time_s;
    ReportProgress(progress, "locate", i, n, out.name);
    try {
      const QueryImage q = LoadQueryImage(in.path.string());
      out.width = q.image.width;
      out.height = q.image.height;
      out.timings_s["read"] = watch.Seconds();
      ReadAttitudeAndHeight(in, dem, options, &out);
      const std::optional<AnchorPrior> anchor =
          timeline.PriorAt({out.capture_time_s, out.name}, options);
      if (anchor) AddAnchorHints(*anchor, dem, options, &out);
      ChoosePrior(options, seq, i, anchor, &out);
      LocateOne(in, q, satellite, dem, options, &index, &out);
    } catch (const Error& e) {
      if (e.code() == ExitCode::kUsage) throw;
      out.status = "failed";
      out.reason = e.what();
    } catch (const std::invalid_argument& e) {
      out.status = "failed";
      out.reason = e.what();
    }
    out.timings_s["total"] = watch.Seconds();
    if (out.ok()) seq = SequenceState{LatLon{out.lat, out.lon}, out.capture_time_s, i};
    report.num_ok += out.ok();
    report.num_rejected += out.status == "rejected";
    report.num_failed += out.status == "failed";
    report.photos.push_back(std::move(out));
  }
  const TrackSmoothingReport track = SmoothTrack(options.smoothing, &report);
  report.num_track_checked = track.num_checked;
  report.num_track_flagged = track.num_flagged;
  ReportProgress(progress, "locate", n, n, "done");
  report.time_s = total.Seconds();
  return report;
}

}  // namespace geoalign
