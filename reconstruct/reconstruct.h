#pragma once
// `geoalign reconstruct`: COLMAP structure from motion on the CPU, the ground
// plane and the levelled model, with the GPS prior when photos carry GPS.
//
// Workspace files written (docs/workspace.md):
//   WS/logs/{extract,match,map}.log       each COLMAP child's full output
//   WS/colmap/database.db, sparse/N/      COLMAP's own working files
//   WS/colmap/image_list*.txt             the photos COLMAP was shown
//   WS/model/                             the largest model, binary, SfM frame
//   WS/model_leveled/                     the same in the levelled frame
//   WS/level.json                         leveled_from_model, plane, inliers,
//                                         leveling (up source, gravity estimates)
//   WS/reconstruct.json                   ReconstructReport + effective options

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "core/error.h"
#include "core/json_io.h"
#include "core/progress.h"
#include "reconstruct/colmap_driver.h"
#include "reconstruct/distortion.h"
#include "reconstruct/focal.h"
#include "reconstruct/gps_prior.h"
#include "reconstruct/gravity.h"
#include "reconstruct/ground_plane.h"
#include "reconstruct/image_scan.h"

namespace geoalign {

enum class MatcherType { kAuto, kExhaustive, kSequential, kSpatial };
std::string MatcherTypeName(MatcherType type);
// "auto", "exhaustive", "sequential", "spatial"; throws std::invalid_argument.
MatcherType MatcherTypeFromName(const std::string& name);

// What to do with photos of several sizes.
enum class MixedSizes { kSplitCameras, kError };

struct ReconstructOptions {
  std::string colmap_executable = "colmap";  // looked up on PATH
  // COLMAP camera model for the photos (SIMPLE_RADIAL: robust for drone
  // cameras with a little barrel distortion; OPENCV for wide lenses).
  std::string camera_model = "SIMPLE_RADIAL";
  // One shared camera for all photos of the folder (per size, see
  // mixed_sizes); false: one camera per photo (mixed cameras or zoom).
  bool single_camera = true;
  // Photos of different sizes: one camera per size (default) or an error.
  MixedSizes mixed_sizes = MixedSizes::kSplitCameras;
  // SIFT on the CPU. COLMAP's default (3200 px, 8192 features, first octave
  // -1: ~11k features) makes CPU matching ~3x slower for no registration gain
  // on drone photos; these keep a 30-photo flight under 3 minutes on 2 cores.
  int max_image_size = 1600;
  int max_num_features = 4000;
  int first_octave = 0;
  int num_threads = 0;  // 0 = all cores
  // Matching: exhaustive up to `exhaustive_max_images` photos, then spatial
  // (EXIF GPS on at least 80% of the photos) or sequential (name order).
  MatcherType matcher = MatcherType::kAuto;
  int exhaustive_max_images = 40;
  int exhaustive_block_size = 10;  // smaller blocks, finer progress
  int sequential_overlap = 10;
  int spatial_max_neighbors = 20;
  double spatial_max_distance_m = 150.0;
  // Several partial models: keep the largest (the others are reported), or
  // fail with exit 4.
  bool keep_largest_model = true;
  // Fewer usable photos is bad input (exit 3).
  int min_num_images = 3;
  // Fewer registered photos than this share of the usable ones is a failed
  // reconstruction (exit 4); fewer than 3 always is.
  double min_registered_fraction = 0.5;
  // The focal weighed between COLMAP's and the EXIF's (reconstruct/focal.h).
  FocalOptions focal;
  // How well the flight fixes the radial distortion, and so the cameras'
  // spread over the ground (reconstruct/distortion.h).
  DistortionOptions distortion;
  GroundPlaneOptions ground;
  // The levelled +Z: gravity (GPS vertical, then the DJI gimbal) when the
  // photos give it precisely enough, else the ground plane's normal
  // (reconstruct/gravity.h). The ground passes through Z = 0 either way.
  LevelUp level_up = LevelUp::kAuto;
  GravityOptions gravity;
  bool fit_gps_prior = true;
  GpsPriorOptions gps;

  bool IsValid(std::string* error) const;
  // The matcher `kAuto` resolves to for a set of photos.
  MatcherType ResolveMatcher(int num_images, int num_with_gps) const;
};

Json JsonFromReconstructOptions(const ReconstructOptions& options);

struct ModelSummary {
  std::string path;  // WS/colmap/sparse/N
  int num_images = 0;
  int num_points = 0;
  size_t num_observations = 0;
};

// How a reconstruction ended: kBadInput (exit 3: unusable photos, no COLMAP,
// an unwritable workspace) or kFailed (exit 4: COLMAP made no usable model,
// no ground plane, no levelled frame).
enum class ReconstructStatus { kOk, kBadInput, kFailed };
std::string ReconstructStatusName(ReconstructStatus status);  // "ok", "bad_input", "failed"
ExitCode ExitCodeOf(ReconstructStatus status);

struct ReconstructReport {
  ReconstructStatus status = ReconstructStatus::kFailed;
  std::string reason;  // why, when not ok (the message names the file or log)
  bool ok() const { return status == ReconstructStatus::kOk; }

  std::string images_dir;  // absolute
  std::string workspace;   // absolute
  int num_files = 0;       // files seen in the folder
  ImageScanReport scan;    // usable photos and skipped files with reasons
  int num_cameras = 0;     // COLMAP cameras (size groups)
  MatcherType matcher = MatcherType::kExhaustive;
  std::vector<ColmapStageReport> stages;
  std::vector<ModelSummary> models;       // every model COLMAP made
  int chosen_model = -1;                  // index into models
  std::vector<std::string> registered;    // names
  std::vector<std::string> unregistered;  // usable but not in the chosen model
  int num_points = 0;
  FocalReport focal;            // COLMAP's focal against the EXIF's
  DistortionReport distortion;  // k1's profile and the cameras' spread sigma
  GroundPlaneReport ground;
  LevelingReport leveling;                  // the up direction chosen, leveled_from_model
  std::optional<GpsPriorReport> gps_prior;  // when photos carry GPS
  // Heights the prior was fitted on: "dji_relative_altitude" (XMP, above
  // take-off), "exif_gps_altitude" or "none" (0 for all).
  std::string gps_altitude_source;
  std::vector<std::string> warnings;
  // Seconds: COLMAP's stages and our own steps.
  double colmap_time_s = 0.0;
  double colmap_cpu_time_s = 0.0;  // CPU seconds of the COLMAP children
  double scan_time_s = 0.0, model_io_time_s = 0.0, ground_time_s = 0.0, gps_time_s = 0.0;
  double total_time_s = 0.0;
};

Json JsonFromReconstructReport(const ReconstructReport& report, const ReconstructOptions& options);

// level.json: the ground plane, leveled_from_model and how up was chosen.
Json JsonFromLevel(const ReconstructReport& report, const ReconstructOptions& options);

// Runs everything and writes the workspace files listed above; the report
// (WS/reconstruct.json, with "status" and "reason") is returned and written
// also when the reconstruction fails: unusable input (kBadInput, naming the
// file or folder), COLMAP failing, registering too few photos or no ground
// plane (kFailed, with the reason; nothing half-written is left as
// WS/model_leveled or WS/level.json). Throws Error(kUsage) for invalid
// options (nothing is written then).
ReconstructReport ReconstructWorkspace(const ReconstructOptions& options,
                                       const std::filesystem::path& images_dir,
                                       const std::filesystem::path& workspace,
                                       const ProgressCallback& progress = {});

// Error(ExitCodeOf(report.status), report.reason) unless the report is ok.
void ThrowIfFailed(const ReconstructReport& report);

// ReconstructWorkspace, then ThrowIfFailed: for callers that want the
// failure as an exception.
ReconstructReport RunReconstruction(const ReconstructOptions& options,
                                    const std::filesystem::path& images_dir,
                                    const std::filesystem::path& workspace,
                                    const ProgressCallback& progress = {});

}  // namespace geoalign
