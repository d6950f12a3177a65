#include "reconstruct/reconstruct.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <sstream>
#include <stdexcept>

#include "core/camera.h"
#include "core/cancel.h"
#include "core/error.h"
#include "core/file_util.h"
#include "core/format.h"
#include "core/log.h"
#include "core/options.h"
#include "core/timer.h"
#include "reconstruct/colmap_model.h"

namespace geoalign {
namespace fs = std::filesystem;

std::string MatcherTypeName(MatcherType type) {
  switch (type) {
    case MatcherType::kAuto:
      return "auto";
    case MatcherType::kExhaustive:
      return "exhaustive";
    case MatcherType::kSequential:
      return "sequential";
    case MatcherType::kSpatial:
      return "spatial";
  }
  return "auto";
}

MatcherType MatcherTypeFromName(const std::string& name) {
  for (auto t : {MatcherType::kAuto, MatcherType::kExhaustive, MatcherType::kSequential,
                 MatcherType::kSpatial}) {
    if (MatcherTypeName(t) == name) return t;
  }
  throw std::invalid_argument("unknown matcher '" + name +
                              "' (auto, exhaustive, sequential, spatial)");
}

bool ReconstructOptions::IsValid(std::string* error) const {
  if (colmap_executable.empty()) return *error = "colmap_executable is empty", false;
  try {
    CameraModelFromName(camera_model);
  } catch (const std::invalid_argument& e) {
    return *error = e.what(), false;
  }
  if (max_image_size < 100) return *error = "max_image_size must be >= 100", false;
  if (max_num_features < 100) return *error = "max_num_features must be >= 100", false;
  if (first_octave < -1 || first_octave > 3) return *error = "first_octave must be in -1..3", false;
  if (num_threads < 0) return *error = "num_threads must be >= 0 (0 = all cores)", false;
  if (exhaustive_max_images < 2) return *error = "exhaustive_max_images must be >= 2", false;
  if (exhaustive_block_size < 2) return *error = "exhaustive_block_size must be >= 2", false;
  if (sequential_overlap < 1) return *error = "sequential_overlap must be >= 1", false;
  if (spatial_max_neighbors < 1) return *error = "spatial_max_neighbors must be >= 1", false;
  if (!(spatial_max_distance_m > 0)) return *error = "spatial_max_distance_m must be > 0", false;
  if (min_num_images < 3) return *error = "min_num_images must be >= 3", false;
  if (!(min_registered_fraction >= 0 && min_registered_fraction <= 1)) {
    return *error = "min_registered_fraction must be in [0, 1]", false;
  }
  return focal.IsValid(error) && distortion.IsValid(error) && ground.IsValid(error) &&
         gravity.IsValid(error) && gps.IsValid(error);
}

MatcherType ReconstructOptions::ResolveMatcher(int num_images, int num_with_gps) const {
  if (matcher != MatcherType::kAuto) return matcher;
  if (num_images <= exhaustive_max_images) return MatcherType::kExhaustive;
  if (num_with_gps >= 0.8 * num_images) return MatcherType::kSpatial;
  return MatcherType::kSequential;
}

Json JsonFromReconstructOptions(const ReconstructOptions& o) {
  Json j;
  j["colmap_executable"] = o.colmap_executable;
  j["camera_model"] = o.camera_model;
  j["single_camera"] = o.single_camera;
  j["mixed_sizes"] = o.mixed_sizes == MixedSizes::kSplitCameras ? "split_cameras" : "error";
  j["max_image_size"] = o.max_image_size;
  j["max_num_features"] = o.max_num_features;
  j["first_octave"] = o.first_octave;
  j["num_threads"] = o.num_threads;
  j["matcher"] = MatcherTypeName(o.matcher);
  j["exhaustive_max_images"] = o.exhaustive_max_images;
  j["exhaustive_block_size"] = o.exhaustive_block_size;
  j["sequential_overlap"] = o.sequential_overlap;
  j["spatial_max_neighbors"] = o.spatial_max_neighbors;
  j["spatial_max_distance_m"] = o.spatial_max_distance_m;
  j["keep_largest_model"] = o.keep_largest_model;
  j["min_num_images"] = o.min_num_images;
  j["min_registered_fraction"] = o.min_registered_fraction;
  j["ground"] = {{"threshold_fraction", o.ground.threshold_fraction},
                 {"min_inlier_fraction", o.ground.min_inlier_fraction},
                 {"max_planes", o.ground.max_planes},
                 {"ransac_iterations", o.ground.ransac_iterations},
                 {"min_cameras_above_fraction", o.ground.min_cameras_above_fraction},
                 {"max_view_angle_deg", o.ground.max_view_angle_deg},
                 {"max_below_fraction", o.ground.max_below_fraction}};
  j["focal"] = {{"enabled", o.focal.enabled},
                {"convention_sigma_fraction", o.focal.convention_sigma_fraction},
                {"focal_plane_sigma_fraction", o.focal.focal_plane_sigma_fraction},
                {"rms_tolerance_fraction", o.focal.rms_tolerance_fraction},
                {"min_change_fraction", o.focal.min_change_fraction}};
  j["distortion"] = {{"enabled", o.distortion.enabled},
                     {"k1_step", o.distortion.k1_step},
                     {"rms_tolerance_fraction", o.distortion.rms_tolerance_fraction},
                     {"max_spread_sigma_rel", o.distortion.max_spread_sigma_rel}};
  j["level_up"] = LevelUpName(o.level_up);
  j["gravity"] = JsonFromGravityOptions(o.gravity);
  j["fit_gps_prior"] = o.fit_gps_prior;
  j["gps"] = {{"inlier_threshold_m", o.gps.inlier_threshold_m},
              {"min_num_cameras", o.gps.min_num_cameras},
              {"min_inlier_fraction", o.gps.min_inlier_fraction},
              {"min_extent_m", o.gps.min_extent_m},
              {"noise_sigmas", o.gps.noise_sigmas}};
  return j;
}

namespace {

std::string SkippedList(const std::vector<SkippedFile>& skipped, size_t max_items = 5) {
  std::string s;
  for (size_t i = 0; i < skipped.size() && i < max_items; ++i) {
    s += (i ? "; " : "") + skipped[i].name + ": " + skipped[i].reason;
  }
  if (skipped.size() > max_items) s += "; ...";
  return s;
}

std::string Threads(int n) { return std::to_string(n == 0 ? -1 : n); }

void Warn(ReconstructReport* report, const std::string& message) {
  LogWarning(message);
  report->warnings.push_back(message);
}

// A folder's contents replaced: the old one removed first (stale COLMAP state
// must not leak into a new run).
void FreshDirectory(const fs::path& dir) {
  std::error_code ec;
  fs::remove_all(dir, ec);
  fs::create_directories(dir, ec);
  if (ec) throw BadInput(dir.string(), "cannot create folder: " + ec.message());
}

}  // namespace

Json JsonFromLevel(const ReconstructReport& r, const ReconstructOptions& options) {
  Json j = JsonFromGroundPlaneReport(r.ground, options.ground);
  // The ground plane's own levelling, for comparison; the frame of
  // model_leveled is `leveled_from_model`, whose +Z is `leveling.up_source`.
  j["leveled_from_model_ground_normal"] = j["leveled_from_model"];
  j["leveled_from_model"] = JsonFromMatrix(r.leveling.leveled_from_model.ToMatrix4());
  j["leveling"] = JsonFromLevelingReport(r.leveling);
  j["leveling"]["mode"] = LevelUpName(options.level_up);
  return j;
}

Json JsonFromReconstructReport(const ReconstructReport& r, const ReconstructOptions& options) {
  Json j;
  j["status"] = ReconstructStatusName(r.status);
  j["reason"] = r.reason;
  j["images_dir"] = r.images_dir;
  j["workspace"] = r.workspace;
  j["num_files"] = r.num_files;
  j["num_images_used"] = r.scan.images.size();
  j["num_skipped"] = r.scan.skipped.size();
  Json skipped = Json::array();
  for (const auto& s : r.scan.skipped) skipped.push_back({{"name", s.name}, {"reason", s.reason}});
  j["skipped"] = skipped;
  j["num_registered"] = r.registered.size();
  j["registered"] = r.registered;
  j["unregistered"] = r.unregistered;
  j["num_points"] = r.num_points;
  j["num_cameras"] = r.num_cameras;
  j["matcher"] = MatcherTypeName(r.matcher);
  Json models = Json::array();
  for (size_t i = 0; i < r.models.size(); ++i) {
    const auto& m = r.models[i];
    models.push_back({{"path", m.path},
                      {"num_images", m.num_images},
                      {"num_points", m.num_points},
                      {"num_observations", m.num_observations},
                      {"chosen", static_cast<int>(i) == r.chosen_model}});
  }
  j["models"] = models;
  j["focal"] = JsonFromFocalReport(r.focal);
  j["distortion"] = JsonFromDistortionReport(r.distortion);
  j["level"] = {{"num_inliers", r.ground.num_inliers},
                {"num_points", r.ground.num_points},
                {"threshold", r.ground.threshold},
                {"rms_residual", r.ground.rms_residual},
                {"up_source", r.leveling.up_source},
                {"tilt_sigma_deg", r.leveling.tilt_sigma_deg},
                {"ground_slope_deg", r.leveling.ground_slope_deg},
                {"file", "level.json"}};
  if (r.gps_prior) {
    j["gps_prior"] = JsonFromGpsPriorReport(*r.gps_prior);
  } else {
    j["gps_prior"] = nullptr;
  }
  // EXIF summary and per-image metadata.
  int with_gps = 0, with_xmp = 0;
  Json images = Json::array();
  std::map<std::string, bool> registered;
  for (const auto& n : r.registered) registered[n] = true;
  for (const auto& im : r.scan.images) {
    with_gps += im.metadata.gps.has_value();
    with_xmp += im.metadata.relative_altitude_m.has_value();
    Json e = JsonFromImageMetadata(im.metadata);
    Json entry = {{"name", im.name}, {"registered", registered.count(im.name) > 0}};
    entry.update(e);
    images.push_back(entry);
  }
  j["exif_summary"] = {{"with_gps", with_gps},
                       {"with_dji_xmp", with_xmp},
                       {"make", r.scan.images.empty() ? "" : r.scan.images[0].metadata.make},
                       {"model", r.scan.images.empty() ? "" : r.scan.images[0].metadata.model}};
  j["images"] = images;
  Json stages = Json::array();
  Json timings;
  for (const auto& s : r.stages) {
    stages.push_back({{"stage", s.stage},
                      {"argv", s.argv},
                      {"log", s.log_path},
                      {"time_s", s.time_s},
                      {"cpu_time_s", s.cpu_time_s},
                      {"progress_done", s.progress_done}});
    timings[s.stage + "_s"] = timings.contains(s.stage + "_s")
                                  ? timings[s.stage + "_s"].get<double>() + s.time_s
                                  : s.time_s;
  }
  timings["colmap_s"] = r.colmap_time_s;
  timings["colmap_cpu_s"] = r.colmap_cpu_time_s;
  timings["scan_s"] = r.scan_time_s;
  timings["model_io_s"] = r.model_io_time_s;
  timings["ground_s"] = r.ground_time_s;
  timings["gps_s"] = r.gps_time_s;
  timings["total_s"] = r.total_time_s;
  const double ours = r.total_time_s - r.colmap_time_s;
  timings["overhead_percent"] = r.colmap_time_s > 0 ? 100.0 * ours / r.colmap_time_s : 0.0;
  j["colmap_stages"] = stages;
  j["timings"] = timings;
  j["warnings"] = r.warnings;
  j["options"] = JsonFromReconstructOptions(options);
  return j;
}

std::string ReconstructStatusName(ReconstructStatus status) {
  switch (status) {
    case ReconstructStatus::kOk:
      return "ok";
    case ReconstructStatus::kBadInput:
      return "bad_input";
    case ReconstructStatus::kFailed:
      return "failed";
  }
  return "failed";
}

ExitCode ExitCodeOf(ReconstructStatus status) {
  switch (status) {
    case ReconstructStatus::kOk:
      return ExitCode::kOk;
    case ReconstructStatus::kBadInput:
      return ExitCode::kBadInput;
    case ReconstructStatus::kFailed:
      return ExitCode::kNoAnswer;
  }
  return ExitCode::kInternal;
}

void ThrowIfFailed(const ReconstructReport& report) {
  if (!report.ok()) throw Error(ExitCodeOf(report.status), report.reason);
}

namespace {

// What the steps of one reconstruction share.
struct ReconstructRun {
  ReconstructRun(const ReconstructOptions& o, const ProgressCallback& p, ReconstructReport* r)
      : options(o), progress(p), report(r) {}
  const ReconstructOptions& options;
  const ProgressCallback& progress;
  ReconstructReport* report;
  fs::path ws, images_abs, colmap_dir, logs, sparse;
  std::string database;
  // Photos grouped by size: COLMAP's single camera needs one size.
  std::map<std::pair<int, int>, std::vector<const ScannedImage*>> by_size;
  int num_usable = 0, num_with_gps = 0;
  ColmapModel model;    // the chosen model, SfM frame
  ColmapModel leveled;  // the same, levelled
  // Registered cameras with GPS: levelled-model index and (lat, lon, height).
  std::vector<Eigen::Vector3d> gps_lla;
  std::vector<int> gps_image_index;

  std::string MapLog() const { return (logs / "map.log").string(); }
};

// 1. The photos COLMAP may see, grouped by size.
void ScanPhotos(ReconstructRun* run) {
  ReconstructReport& report = *run->report;
  Stopwatch watch;
  ReportProgress(run->progress, "scan", 0, 0, "checking photos");
  report.scan = ScanImageFolder(run->images_abs);
  report.num_files = static_cast<int>(report.scan.images.size() + report.scan.skipped.size());
  report.scan_time_s = watch.Seconds();
  for (const auto& s : report.scan.skipped) {
    Warn(&report, "skipping " + (run->images_abs / s.name).string() + ": " + s.reason);
  }
  const int num_usable = run->num_usable = static_cast<int>(report.scan.images.size());
  if (report.num_files == 0) throw BadInput(report.images_dir, "the folder holds no files");
  if (num_usable == 0) {
    throw BadInput(report.images_dir,
                   "no usable photos (" + SkippedList(report.scan.skipped) + ")");
  }
  if (num_usable < run->options.min_num_images) {
    throw BadInput(
        report.images_dir,
        "only " + std::to_string(num_usable) + " usable photo(s), need at least " +
            std::to_string(run->options.min_num_images) +
            (report.scan.skipped.empty() ? std::string()
                                         : " (skipped: " + SkippedList(report.scan.skipped) + ")"));
  }
  ReportProgress(run->progress, "scan", num_usable, num_usable, "usable photos");
  for (const auto& im : report.scan.images) run->by_size[{im.width, im.height}].push_back(&im);
  if (run->by_size.size() > 1) {
    std::string sizes;
    for (const auto& [size, ims] : run->by_size) {
      sizes += (sizes.empty() ? "" : ", ") + std::to_string(size.first) + "x" +
               std::to_string(size.second) + " (" + std::to_string(ims.size()) + ", e.g. " +
               ims.front()->name + ")";
    }
    if (run->options.mixed_sizes == MixedSizes::kError) {
      throw BadInput(report.images_dir, "photos of different sizes: " + sizes);
    }
    Warn(&report, "photos of different sizes, one camera per size: " + sizes);
  }
  for (const auto& im : report.scan.images) run->num_with_gps += im.metadata.gps.has_value();
}

// 2a. The workspace's COLMAP folders, from a clean state.
void PrepareColmapFolders(ReconstructRun* run) {
  std::error_code ec;
  run->colmap_dir = run->ws / "colmap";
  run->logs = run->ws / "logs";
  fs::create_directories(run->ws, ec);
  if (ec) throw BadInput(run->ws.string(), "cannot create the workspace: " + ec.message());
  FreshDirectory(run->colmap_dir);
  fs::create_directories(run->logs, ec);
  run->database = (run->colmap_dir / "database.db").string();
  run->sparse = run->colmap_dir / "sparse";
}

// The wall and CPU time of the COLMAP stages from `first` on, added to the report's.
void AddColmapTimes(ReconstructReport* report, size_t first) {
  for (size_t i = first; i < report->stages.size(); ++i) {
    report->colmap_time_s += report->stages[i].time_s;
    report->colmap_cpu_time_s += report->stages[i].cpu_time_s;
  }
}

// 2b. Feature extraction, one COLMAP call per size group.
void ExtractFeatures(ReconstructRun* run) {
  const ReconstructOptions& options = run->options;
  ReconstructReport& report = *run->report;
  const bool grouped = run->by_size.size() > 1;
  int group = 0;
  int64_t extracted_before = 0;
  for (const auto& [size, ims] : run->by_size) {
    const std::string suffix = grouped ? "_" + std::to_string(group) : "";
    const fs::path list = run->colmap_dir / ("image_list" + suffix + ".txt");
    std::string text;
    for (const auto* im : ims) text += im->name + "\n";
    WriteFileAtomic(list, text);
    std::vector<std::string> argv = {options.colmap_executable,
                                     "feature_extractor",
                                     "--database_path",
                                     run->database,
                                     "--image_path",
                                     run->images_abs.string(),
                                     "--image_list_path",
                                     list.string(),
                                     "--ImageReader.camera_model",
                                     options.camera_model,
                                     "--SiftExtraction.use_gpu",
                                     "0",
                                     "--SiftExtraction.num_threads",
                                     Threads(options.num_threads),
                                     "--SiftExtraction.max_image_size",
                                     std::to_string(options.max_image_size),
                                     "--SiftExtraction.max_num_features",
                                     std::to_string(options.max_num_features),
                                     "--SiftExtraction.first_octave",
                                     std::to_string(options.first_octave)};
    if (options.single_camera) {
      argv.insert(argv.end(), {"--ImageReader.single_camera", "1"});
    } else {
      argv.insert(argv.end(), {"--ImageReader.single_camera_per_image", "1"});
    }
    const std::string log = (run->logs / ("extract" + suffix + ".log")).string();
    // Progress over all groups.
    const int64_t offset = extracted_before;
    const int num_usable = run->num_usable;
    const ProgressCallback& progress = run->progress;
    ProgressCallback group_progress = [&, offset](const ProgressEvent& e) {
      ReportProgress(progress, "extract", offset + e.done, num_usable, e.message);
    };
    report.stages.push_back(RunColmapStage("extract", argv, log, num_usable, group_progress));
    extracted_before += static_cast<int64_t>(ims.size());
    ++group;
  }
  report.num_cameras =
      options.single_camera ? static_cast<int>(run->by_size.size()) : run->num_usable;
}

// 2c. Matching, with the matcher kAuto resolves to.
void MatchFeatures(ReconstructRun* run) {
  const ReconstructOptions& options = run->options;
  ReconstructReport& report = *run->report;
  report.matcher = options.ResolveMatcher(run->num_usable, run->num_with_gps);
  std::vector<std::string> argv = {options.colmap_executable,
                                   "",
                                   "--database_path",
                                   run->database,
                                   "--SiftMatching.use_gpu",
                                   "0",
                                   "--SiftMatching.num_threads",
                                   Threads(options.num_threads)};
  int64_t total = 0;
  switch (report.matcher) {
    case MatcherType::kAuto:
    case MatcherType::kExhaustive:
      argv[1] = "exhaustive_matcher";
      argv.insert(argv.end(), {"--ExhaustiveMatching.block_size",
                               std::to_string(options.exhaustive_block_size)});
      break;
    case MatcherType::kSequential:
      argv[1] = "sequential_matcher";
      argv.insert(argv.end(),
                  {"--SequentialMatching.overlap", std::to_string(options.sequential_overlap),
                   "--SequentialMatching.quadratic_overlap", "1"});
      total = run->num_usable;
      break;
    case MatcherType::kSpatial:
      argv[1] = "spatial_matcher";
      argv.insert(
          argv.end(),
          {"--SpatialMatching.is_gps", "1", "--SpatialMatching.ignore_z", "1",
           "--SpatialMatching.max_num_neighbors", std::to_string(options.spatial_max_neighbors),
           "--SpatialMatching.max_distance", std::to_string(options.spatial_max_distance_m)});
      total = run->num_usable;
      break;
  }
  report.stages.push_back(
      RunColmapStage("match", argv, (run->logs / "match.log").string(), total, run->progress));
}

// 2d. The mapper, then COLMAP's total times.
void MapModels(ReconstructRun* run) {
  const ReconstructOptions& options = run->options;
  ReconstructReport& report = *run->report;
  std::error_code ec;
  fs::create_directories(run->sparse, ec);
  std::vector<std::string> argv = {options.colmap_executable,
                                   "mapper",
                                   "--database_path",
                                   run->database,
                                   "--image_path",
                                   run->images_abs.string(),
                                   "--output_path",
                                   run->sparse.string(),
                                   "--Mapper.num_threads",
                                   Threads(options.num_threads)};
  report.stages.push_back(
      RunColmapStage("map", argv, run->MapLog(), run->num_usable, run->progress));
  AddColmapTimes(&report, 0);
}

// 3a. Every model COLMAP made, read; the largest kept in run->model.
void ReadModels(ReconstructRun* run) {
  ReconstructReport& report = *run->report;
  std::error_code ec;
  std::vector<fs::path> model_dirs;
  for (fs::directory_iterator it(run->sparse, ec), end; !ec && it != end; it.increment(ec)) {
    if (it->is_directory() &&
        (fs::exists(it->path() / "cameras.bin") || fs::exists(it->path() / "cameras.txt"))) {
      model_dirs.push_back(it->path());
    }
  }
  std::sort(model_dirs.begin(), model_dirs.end());
  if (model_dirs.empty()) {
    throw NoAnswer("COLMAP made no model from " + std::to_string(run->num_usable) +
                   " photos (too little overlap or texture?); see " + run->MapLog());
  }
  ColmapModel& model = run->model;
  for (size_t i = 0; i < model_dirs.size(); ++i) {
    ColmapModel m = ReadColmapModel(model_dirs[i]);
    report.models.push_back({model_dirs[i].string(), static_cast<int>(m.images.size()),
                             static_cast<int>(m.points.size()), m.NumObservations()});
    if (report.chosen_model < 0 || m.images.size() > model.images.size() ||
        (m.images.size() == model.images.size() && m.points.size() > model.points.size())) {
      report.chosen_model = static_cast<int>(i);
      model = std::move(m);
    }
  }
}

// 3b. The largest model: several are a warning (or a failure), too few
// registered photos a failure; written as WS/model.
void ChooseModel(ReconstructRun* run) {
  ReconstructReport& report = *run->report;
  const ColmapModel& model = run->model;
  if (report.models.size() > 1) {
    std::string others;
    for (size_t i = 0; i < report.models.size(); ++i) {
      if (static_cast<int>(i) == report.chosen_model) continue;
      others +=
          (others.empty() ? "" : ", ") + std::to_string(report.models[i].num_images) + " photos";
    }
    if (!run->options.keep_largest_model) {
      throw NoAnswer("COLMAP split the flight into " + std::to_string(report.models.size()) +
                     " models (largest " + std::to_string(model.images.size()) +
                     " photos; others: " + others + ")");
    }
    Warn(&report, "COLMAP split the flight into " + std::to_string(report.models.size()) +
                      " models; keeping the largest (" + std::to_string(model.images.size()) +
                      " photos), dropping " + others);
  }
  for (const auto& im : model.images) report.registered.push_back(im.name);
  std::sort(report.registered.begin(), report.registered.end());
  for (const auto& im : report.scan.images) {
    if (!std::binary_search(report.registered.begin(), report.registered.end(), im.name)) {
      report.unregistered.push_back(im.name);
    }
  }
  report.num_points = static_cast<int>(model.points.size());
  const int num_registered = static_cast<int>(model.images.size());
  if (num_registered < 3 ||
      num_registered < run->options.min_registered_fraction * run->num_usable) {
    throw NoAnswer("COLMAP registered only " + std::to_string(num_registered) + " of " +
                   std::to_string(run->num_usable) + " photos; see " + run->MapLog());
  }
  if (!report.unregistered.empty()) {
    std::string names;
    for (size_t i = 0; i < report.unregistered.size() && i < 5; ++i) {
      names += (i ? ", " : "") + report.unregistered[i];
    }
    Warn(&report, std::to_string(report.unregistered.size()) + " photo(s) not registered: " +
                      names + (report.unregistered.size() > 5 ? ", ..." : ""));
  }
  // Nothing from an earlier run may pass for this one's answer.
  std::error_code ec;
  fs::remove(run->ws / "level.json", ec);
  fs::remove_all(run->ws / "model_leveled", ec);
}

// 3c. The focal weighed against the EXIF's (reconstruct/focal.h); the model
// written as WS/model.
void WeighFocal(ReconstructRun* run) {
  ReconstructReport& report = *run->report;
  const FocalOptions& options = run->options.focal;
  FocalReport& focal = report.focal;
  ColmapModel& model = run->model;
  if (!model.cameras.empty()) focal.colmap_px = model.cameras[0].params.at(0);
  std::vector<std::optional<FocalPrior>> priors;
  for (const auto& im : report.scan.images) {
    if (std::binary_search(report.registered.begin(), report.registered.end(), im.name)) {
      priors.push_back(FocalPriorFromMetadata(im.metadata, options));
    }
  }
  if (!options.enabled) {
    focal.reason = "switched off";
  } else if (model.cameras.size() != 1) {
    focal.reason = std::to_string(model.cameras.size()) + " cameras (a single camera is weighed)";
  } else if (priors.empty() || !priors.front() ||
             std::any_of(priors.begin(), priors.end(), [&](const auto& p) {
               return !p || std::abs(p->focal_px - priors.front()->focal_px) >
                                1e-6 * priors.front()->focal_px;
             })) {
    focal.reason = "the photos give no single EXIF focal";
  } else {
    const size_t before = report.stages.size();
    try {
      focal = WeighModelFocal(run->options.colmap_executable, *priors.front(), options,
                              run->colmap_dir / "focal", run->logs, &model, &report.stages);
    } catch (const Error& e) {
      // COLMAP's model stands (it is untouched until the weighing succeeds);
      // an interrupt is not a failure of the weighing.
      ThrowIfInterrupted("reconstruct");
      if (e.code() != ExitCode::kNoAnswer) throw;
      focal.reason = std::string("not weighed: ") + e.what();
      Warn(&report, "the focal was not weighed against the EXIF's: " + std::string(e.what()));
    }
    AddColmapTimes(&report, before);
    if (focal.weighing && focal.weighing->disagreement_sigmas > 3.0) {
      Warn(&report, "COLMAP's focal " + FormatFixed(focal.colmap_px, 1) + " px and the EXIF's " +
                        FormatFixed(priors.front()->focal_px, 1) + " px (" +
                        priors.front()->source + ") disagree by " +
                        FormatFixed(focal.weighing->disagreement_sigmas, 1) +
                        " sigma; the focal used is " + FormatFixed(focal.final_px, 1) + " px");
    }
  }
  const Stopwatch watch;
  WriteColmapModelFolderAtomic(model, run->ws / "model");
  report.model_io_time_s += watch.Seconds();
}

// 3d. How well the flight fixes k1, and so the cameras' spread over the
// ground (reconstruct/distortion.h); the model is left as it is. A failed
// profile leaves the spread unmeasured, with a warning.
void ProfileDistortion(ReconstructRun* run) {
  ReconstructReport& report = *run->report;
  const DistortionOptions& options = run->options.distortion;
  DistortionReport& d = report.distortion;
  if (!options.enabled) {
    d.reason = "switched off";
    return;
  }
  const size_t before = report.stages.size();
  try {
    // After the focal's weighing the model is at the free adjustment's
    // minimum already (the same parameters refined): its summary is reused.
    std::optional<BundleAdjusterSummary> at_minimum;
    if (report.focal.status == "kept" || report.focal.status == "adjusted") {
      at_minimum =
          BundleAdjusterSummary{report.focal.final_num_residuals, 0.0, report.focal.final_cost_px};
    }
    d = ProfileModelDistortion(run->options.colmap_executable, options,
                               report.focal.status == "adjusted", run->colmap_dir / "distortion",
                               run->logs, run->model, &report.stages, at_minimum);
  } catch (const Error& e) {
    ThrowIfInterrupted("reconstruct");
    if (e.code() != ExitCode::kNoAnswer) throw;
    d.reason = std::string("not measured: ") + e.what();
    Warn(&report, "the lens distortion's hold on the cameras' spread was not measured: " +
                      std::string(e.what()));
  }
  AddColmapTimes(&report, before);
  if (d.status == "measured" && d.weighing.camera_spread_sigma_rel > 0.01) {
    Warn(&report,
         "the flight fixes the lens distortion loosely: the cameras' spread over the "
         "ground is known to " +
             FormatFixed(100.0 * d.weighing.camera_spread_sigma_rel, 1) +
             "% (1 sigma), so cameras far from the centre carry that share of their "
             "distance in sigma_m");
  }
}

// 4a. The heights of the GPS fixes: DJI's barometric relative altitude
// (steadier than GPS height) when every registered photo with GPS has it.
// Fills run->gps_lla / gps_image_index and returns the model centres of
// those cameras.
std::vector<Eigen::Vector3d> GpsFixes(const std::map<std::string, const ImageMetadata*>& meta,
                                      const std::vector<Eigen::Vector3d>& centers,
                                      ReconstructRun* run, bool* any_gps) {
  auto metadata_of = [&](const std::string& name) -> const ImageMetadata* {
    auto it = meta.find(name);
    return it == meta.end() ? nullptr : it->second;
  };
  const ColmapModel& model = run->model;
  bool all_alt = true, all_rel = true;
  *any_gps = false;
  for (const auto& im : model.images) {
    const ImageMetadata* m = metadata_of(im.name);
    if (!m || !m->gps) continue;
    *any_gps = true;
    all_alt = all_alt && m->gps->altitude_m.has_value();
    all_rel = all_rel && m->relative_altitude_m.has_value();
  }
  run->report->gps_altitude_source = !*any_gps ? "none"
                                     : all_rel ? "dji_relative_altitude"
                                     : all_alt ? "exif_gps_altitude"
                                               : "none";
  std::vector<Eigen::Vector3d> gps_centers_model;
  for (size_t i = 0; i < model.images.size(); ++i) {
    const ImageMetadata* m = metadata_of(model.images[i].name);
    if (!m || !m->gps) continue;
    const double alt = all_rel ? *m->relative_altitude_m : (all_alt ? *m->gps->altitude_m : 0.0);
    gps_centers_model.push_back(centers[i]);
    run->gps_lla.emplace_back(m->gps->latitude_deg, m->gps->longitude_deg, alt);
    run->gps_image_index.push_back(static_cast<int>(i));
  }
  return gps_centers_model;
}

// 4b. Gravity from the flight's plane, the GPS heights and the gimbal angles.
std::vector<GravityEstimate> GravityEstimates(
    const std::map<std::string, const ImageMetadata*>& meta,
    const std::vector<Eigen::Vector3d>& centers, const Eigen::Vector4d& ground_plane,
    ReconstructRun* run) {
  const GravityOptions& o = run->options.gravity;
  std::vector<GravityEstimate> cues;
  cues.push_back(GravityFromFlightPlane(centers, ground_plane, o));
  bool any_gps = false;
  const std::vector<Eigen::Vector3d> gps_centers_model = GpsFixes(meta, centers, run, &any_gps);
  GravityEstimate gps_gravity;
  gps_gravity.source = "gps_vertical";
  const std::string& datum = run->report->gps_altitude_source;
  if (datum == "none") {
    gps_gravity.reason = any_gps ? "GPS without heights" : "no GPS on the registered photos";
  } else {
    const bool baro = datum == "dji_relative_altitude";
    const double drift = baro ? o.baro_altitude_drift_m : o.gnss_altitude_drift_m;
    gps_gravity = GravityFromGps(gps_centers_model, run->gps_lla, drift, o,
                                 baro ? 0.0 : o.gnss_vertical_per_horizontal);
  }
  cues.push_back(gps_gravity);
  std::vector<GimbalObservation> gimbal;
  for (const auto& im : run->model.images) {
    auto it = meta.find(im.name);
    const ImageMetadata* m = it == meta.end() ? nullptr : it->second;
    if (!m || !m->gimbal_pitch_deg || !m->gimbal_roll_deg) continue;
    gimbal.push_back({im.cam_from_world.rotation, *m->gimbal_pitch_deg, *m->gimbal_roll_deg});
  }
  cues.push_back(GravityFromGimbal(gimbal, static_cast<int>(run->model.images.size()), o));
  return cues;
}

// 4. Ground plane, gravity and levelling: run->leveled.
void LevelModel(ReconstructRun* run) {
  ReconstructReport& report = *run->report;
  const ColmapModel& model = run->model;
  Stopwatch watch;
  ReportProgress(run->progress, "level", 0, 1, "ground plane");
  std::vector<Eigen::Vector3d> points, centers, axes;
  points.reserve(model.points.size());
  for (const auto& p : model.points) points.push_back(p.xyz);
  for (const auto& im : model.images) {
    centers.push_back(im.ProjectionCenter());
    axes.push_back(im.cam_from_world.rotation.conjugate() * Eigen::Vector3d::UnitZ());
  }
  report.ground = FitGroundPlane(points, centers, axes, run->options.ground);
  if (!report.ground.success) {
    throw NoAnswer("no ground plane in the model: " + report.ground.reason);
  }
  std::map<std::string, const ImageMetadata*> meta;
  for (const auto& im : report.scan.images) meta[im.name] = &im.metadata;
  const std::vector<GravityEstimate> cues =
      GravityEstimates(meta, centers, report.ground.plane, run);
  std::vector<Eigen::Vector3d> ground_points;
  for (size_t i = 0; i < points.size(); ++i) {
    if (report.ground.inlier_mask[i]) ground_points.push_back(points[i]);
  }
  report.leveling = ChooseLeveling(report.ground, ground_points, cues, run->options.level_up,
                                   run->options.gravity);
  report.ground_time_s = watch.Seconds();
  if (!report.leveling.success) throw NoAnswer("no levelled frame: " + report.leveling.reason);
  for (const auto& w : report.leveling.warnings) Warn(&report, w);
  run->leveled = model;
  run->leveled.Transform(report.leveling.leveled_from_model);
  ReportProgress(run->progress, "level", 1, 1, "up from " + report.leveling.up_source);
}

// 5. The GPS prior (on the levelled cameras).
void FitPrior(ReconstructRun* run) {
  ReconstructReport& report = *run->report;
  Stopwatch watch;
  if (run->options.fit_gps_prior && !run->gps_lla.empty()) {
    std::vector<Eigen::Vector3d> src;
    for (int i : run->gps_image_index) src.push_back(run->leveled.images[i].ProjectionCenter());
    GpsPriorReport gps = FitGpsPrior(src, run->gps_lla, run->options.gps);
    if (!gps.success) Warn(&report, "no GPS prior: " + gps.reason);
    gps.height_datum = report.gps_altitude_source;
    report.gps_prior = gps;
  }
  report.gps_time_s = watch.Seconds();
}

// 6. Outputs: the levelled model first, then level.json (its presence
// means the levelled model is complete); the report is written last, by the caller.
void WriteLeveledOutputs(ReconstructRun* run) {
  Stopwatch watch;
  WriteColmapModelFolderAtomic(run->leveled, run->ws / "model_leveled");
  run->report->model_io_time_s += watch.Seconds();
  WriteJsonFileAtomic(run->ws / "level.json", JsonFromLevel(*run->report, run->options));
}

void ReconstructSteps(ReconstructRun* run) {
  ScanPhotos(run);            // 1
  PrepareColmapFolders(run);  // 2
  ExtractFeatures(run);
  MatchFeatures(run);
  MapModels(run);
  Stopwatch watch;  // 3
  ReadModels(run);
  ChooseModel(run);
  run->report->model_io_time_s += watch.Seconds();
  WeighFocal(run);
  ProfileDistortion(run);
  LevelModel(run);           // 4
  FitPrior(run);             // 5
  WriteLeveledOutputs(run);  // 6
}

// reconstruct.json, also for a failed run (when the workspace can hold it).
void WriteReconstructReport(const ReconstructReport& report, const ReconstructOptions& options) {
  const fs::path ws(report.workspace);
  if (report.ok()) {
    WriteJsonFileAtomic(ws / "reconstruct.json", JsonFromReconstructReport(report, options));
    return;
  }
  try {
    fs::create_directories(ws);
    WriteJsonFileAtomic(ws / "reconstruct.json", JsonFromReconstructReport(report, options));
  } catch (const std::exception& e) {
    LogWarning(std::string("could not write the reconstruct report: ") + e.what());
  }
}

}  // namespace

ReconstructReport ReconstructWorkspace(const ReconstructOptions& options,
                                       const fs::path& images_dir, const fs::path& workspace,
                                       const ProgressCallback& progress) {
  const Stopwatch total;
  ThrowIfInvalid(options, "invalid reconstruct options");
  ReconstructReport report;
  report.images_dir = fs::absolute(images_dir).lexically_normal().string();
  report.workspace = fs::absolute(workspace).lexically_normal().string();
  ReconstructRun run{options, progress, &report};
  run.ws = report.workspace;
  run.images_abs = report.images_dir;
  try {
    std::error_code ec;
    if (!fs::is_directory(images_dir, ec)) throw BadInput(images_dir.string(), "no such folder");
    ReconstructSteps(&run);
    report.status = ReconstructStatus::kOk;
  } catch (const Error& e) {
    if (e.code() != ExitCode::kBadInput && e.code() != ExitCode::kNoAnswer) throw;
    report.status =
        e.code() == ExitCode::kBadInput ? ReconstructStatus::kBadInput : ReconstructStatus::kFailed;
    report.reason = e.what();
  }
  report.total_time_s = total.Seconds();
  WriteReconstructReport(report, options);
  return report;
}

ReconstructReport RunReconstruction(const ReconstructOptions& options, const fs::path& images_dir,
                                    const fs::path& workspace, const ProgressCallback& progress) {
  ReconstructReport report = ReconstructWorkspace(options, images_dir, workspace, progress);
  ThrowIfFailed(report);
  return report;
}

}  // namespace geoalign
