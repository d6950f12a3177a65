#pragma once
// The pipeline of `geoalign run` and `geoalign georef`: reconstruct, render,
// register, georef, export, each a stage recorded in WS/manifest.json. A rerun
// skips stages whose inputs and options did not change; a stage that is
// (re)run first removes its own and every later stage's outputs, so a stale
// georeference can never outlive the inputs it came from.

#include <filesystem>
#include <optional>
#include <string>

#include "core/error.h"
#include "core/progress.h"
#include "reconstruct/reconstruct.h"
#include "register/register.h"

namespace geoalign {

struct PipelineOptions {
  ReconstructOptions reconstruct;

  // Nadir render of the levelled model: the longer side in pixels, and the
  // source: "auto" (true orthophoto, falling back to points as splats),
  // "true_ortho" or "points".
  int render_long_side = 1600;
  std::string render_source = "auto";
  // The render's resolution follows the satellite's: when the GPS prior
  // predicts, or the registration finds, a scale (satellite pixels per render
  // pixel) outside [render_follow_min_scale, render_follow_max_scale], the
  // view is re-rendered at render_follow_scale (longer side kept within the
  // two bounds) and registered again; the first answer is kept when the
  // second does not confirm it. render_follow_scale 0 = never. The aim is
  // about 3x finer than the satellite: a render at the satellite's own
  // resolution verified with far fewer features and a worse fit on the
  // bench, so a fine render is only coarsened when it is extreme.
  double render_follow_scale = 0.35;
  double render_follow_min_scale = 1.0 / 24;
  double render_follow_max_scale = 1.0;
  int render_follow_min_long_side = 512;
  int render_follow_max_long_side = 4096;
  // A trained 3D Gaussian splat model (PLY, frame of WS/model) to render
  // instead of the photos (`--splats`); empty: WS/splats.ply when it exists
  // (pipeline/splats_input.h). The export then writes the splats georeferenced.
  std::string splats;

  RegisterOptions registration;
  // Where the prepared satellite is kept across runs (register/satellite_index.h
  // IndexCacheOptions; empty: memory only).
  std::string index_cache_dir;
  // Where the flight is, when the user knows (the levelled model's scale and
  // heading are unknown to a user, so only a position hint makes sense here);
  // the GPS prior of reconstruct.json adds scale, heading and position.
  std::optional<double> prior_lat, prior_lon;
  double prior_radius_m = 200.0;
  bool use_gps_prior = true;
  // Heading tolerance (degrees) and position radius floor (metres) of the GPS prior.
  double gps_yaw_tolerance_deg = 15.0;
  double gps_radius_floor_m = 40.0;

  // Georeference: output EPSG (0 = the site's UTM zone); vertical reference.
  int epsg = 0;
  std::optional<double> ground_height_m;
  std::string dem;  // DEM raster (`--dem`): the ground height under the render
  // With --dem: the DEM is also a gravity cue (the model's ground fitted to
  // it, the levelling's tilt corrected by the weighed result); --no-dem-tilt.
  bool dem_tilt = true;
  std::string dem_vertical = "auto";  // what its values are: DemOptions::vertical

  bool force = false;  // redo every stage
  int num_threads = 0;

  bool IsValid(std::string* error) const;
};

// The effective options of every stage (report.json "options"); the
// reconstruct stage's only `with_reconstruct`.
Json JsonFromPipelineOptions(const PipelineOptions& options, bool with_reconstruct);

struct PipelineResult {
  ExitCode code = ExitCode::kInternal;
  std::string status = "failed";  // "ok" | "rejected" | "failed" | "interrupted"
  std::string reason;
  std::filesystem::path report_html;
};

// `geoalign run`: every stage. Writes WS/outputs/report.{json,html} whatever
// happens (a failed or rejected run says why and writes no georeference).
// Holds the workspace lock (core/workspace_lock.h) while it runs. A SIGINT or
// SIGTERM (core/cancel.h) stops it before the next stage, with code 130/143;
// a rerun resumes there. Throws only for usage errors and for a workspace that
// another process holds (exit 3, nothing written); other failures are in the result.
PipelineResult RunWholePipeline(const PipelineOptions& options,
                                const std::filesystem::path& images_dir,
                                const std::filesystem::path& satellite,
                                const std::filesystem::path& ws, const ProgressCallback& progress);

// `geoalign georef`: render, register, georef on a reconstructed workspace.
PipelineResult RunGeorefPipeline(const PipelineOptions& options,
                                 const std::filesystem::path& satellite,
                                 const std::filesystem::path& ws, const ProgressCallback& progress);

}  // namespace geoalign
