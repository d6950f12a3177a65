#include "app/pipeline_cli.h"

#include <cstdio>

#include "app/cli.h"
#include "core/error.h"

namespace geoalign {

void AddPipelineFlags(CLI::App* app, PipelineOptions* o, PipelineFlags* f, bool with_reconstruct) {
  if (with_reconstruct) {
    auto& r = o->reconstruct;
    app->add_option("--camera-model", r.camera_model, "COLMAP camera model")->capture_default_str();
    app->add_option("--max-image-size", r.max_image_size, "SIFT on photos downscaled to this (px)")
        ->capture_default_str();
    app->add_option("--max-num-features", r.max_num_features, "SIFT features per photo")
        ->capture_default_str();
    app->add_option("--matcher", f->matcher, "auto, exhaustive, sequential or spatial")
        ->capture_default_str();
    app->add_option("--level-up", f->level_up,
                    "Levelled +Z: auto (gravity from GPS heights or the gimbal when they are "
                    "precise, else the ground normal) or ground (always the ground normal)")
        ->check(CLI::IsMember({"auto", "ground"}))
        ->capture_default_str();
    app->add_flag_callback(
        "--colmap-focal", [&r] { r.focal.enabled = false; },
        "Keep the focal COLMAP refined (by default it is weighed against the EXIF's: on near-nadir "
        "flights the focal and the flight height trade off)");
  }
  app->add_option("--render-size", o->render_long_side, "Nadir render: longer side in pixels")
      ->capture_default_str();
  app->add_option("--render-source", o->render_source, "auto, true_ortho or points")
      ->capture_default_str();
  app->add_option("--render-follow-scale", o->render_follow_scale,
                  "Satellite pixels per render pixel aimed at when the render is re-made to "
                  "follow the satellite's resolution (0 = keep --render-size)")
      ->capture_default_str();
  app->add_option("--splats", o->splats,
                  "A trained 3D Gaussian splatting PLY in the frame of WS/model: the nadir view "
                  "is rendered from it (default: WS/splats.ply when present) and run exports it "
                  "georeferenced");
  app->add_option("--features", f->features, "rootsift, sift, akaze or orb")->capture_default_str();
  app->add_option("--rotation-steps", o->registration.rotation_steps, "Rotation sweep steps")
      ->capture_default_str();
  app->add_option("--min-confidence", o->registration.min_confidence,
                  "Registration confidence gate (0..1)")
      ->capture_default_str();
  app->add_option("--prior-lat", f->prior_lat, "Where the flight is: latitude (degrees)");
  app->add_option("--prior-lon", f->prior_lon, "Where the flight is: longitude (degrees)");
  app->add_option("--prior-radius-m", o->prior_radius_m, "Radius of that position hint (m)")
      ->capture_default_str();
  app->add_flag("--no-gps-prior", f->no_gps_prior, "Ignore the photos' EXIF GPS for registration");
  app->add_flag(
      "--no-dense-search", f->no_dense_search,
      "Registration by features only: no orientation-field search when they find no answer");
  app->add_option("--epsg", o->epsg, "Output CRS (default: the site's UTM zone)");
  app->add_option("--ground-height", f->ground_height,
                  "Ground height above the WGS84 ellipsoid (m), the vertical reference");
  app->add_option("--dem", o->dem,
                  "DEM raster (heights in metres, any CRS) for the vertical reference: the ground "
                  "is put at its median height under the render");
  app->add_flag("--no-dem-tilt", f->no_dem_tilt,
                "With --dem: do not use the DEM as a gravity cue (the model's ground fitted to it "
                "corrects the levelling's tilt)");
  app->add_option("--dem-vertical", o->dem_vertical,
                  "What the DEM's heights are when its CRS names no vertical datum: auto (EGM96, "
                  "warned), ellipsoid, or EPSG:NNNN (a vertical CRS)")
      ->capture_default_str();
  app->add_flag("--force", o->force, "Redo every stage");
  f->index_cache = DefaultIndexCacheDir();
  AddIndexCacheFlags(app, &f->index_cache, &f->no_index_cache);
}

void ApplyPipelineFlags(const CLI::App& app, const PipelineFlags& f, int threads,
                        PipelineOptions* o) {
  try {
    o->reconstruct.matcher = MatcherTypeFromName(f.matcher);
  } catch (const std::invalid_argument& e) {
    throw UsageError(std::string("--matcher: ") + e.what());
  }
  try {
    o->reconstruct.level_up = LevelUpFromName(f.level_up);
  } catch (const std::invalid_argument& e) {
    throw UsageError(std::string("--level-up: ") + e.what());
  }
  if (!ParseFeatureType(f.features, &o->registration.features.type)) {
    throw UsageError("--features: unknown feature type '" + f.features + "'");
  }
  o->use_gps_prior = !f.no_gps_prior;
  o->dem_tilt = !f.no_dem_tilt;
  o->index_cache_dir = f.no_index_cache ? "" : f.index_cache;
  o->registration.dense_search = !f.no_dense_search;
  if (app.count("--prior-lat") || app.count("--prior-lon")) {
    if (!app.count("--prior-lat") || !app.count("--prior-lon")) {
      throw UsageError("--prior-lat and --prior-lon go together");
    }
    o->prior_lat = f.prior_lat;
    o->prior_lon = f.prior_lon;
  }
  if (app.count("--ground-height")) o->ground_height_m = f.ground_height;
  if (!o->dem.empty()) RequireReadableFile(o->dem, "--dem");
  if (!o->splats.empty()) RequireReadableFile(o->splats, "--splats");
  o->num_threads = threads;
  o->reconstruct.num_threads = threads;
  o->registration.num_threads = threads;
  std::string error;
  if (!o->IsValid(&error)) throw UsageError(error);
}

int ReportPipelineResult(const PipelineResult& r) {
  if (r.code != ExitCode::kOk) std::fprintf(stderr, "error: %s\n", r.reason.c_str());
  if (!r.report_html.empty())
    std::printf("%s; report: %s\n", r.status.c_str(), r.report_html.c_str());
  return static_cast<int>(r.code);
}

}  // namespace geoalign
