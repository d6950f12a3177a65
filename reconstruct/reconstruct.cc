#include "reconstruct/reconstruct.h"

#include <algorithm>
#include <chrono>
#include <map>
#include <sstream>
#include <stdexcept>

#include "core/camera.h"
#include "core/error.h"
#include "core/file_util.h"
#include "core/log.h"
#include "reconstruct/colmap_model.h"

namespace geoalign {
namespace fs = std::filesystem;

std::string MatcherTypeName(MatcherType type) {
  switch (type) {
    case MatcherType::kAuto: return "auto";
    case MatcherType::kExhaustive: return "exhaustive";
    case MatcherType::kSequential: return "sequential";
    case MatcherType::kSpatial: return "spatial";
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
  return ground.IsValid(error) && gravity.IsValid(error) && gps.IsValid(error);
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
  j["level_up"] = LevelUpName(o.level_up);
  j["gravity"] = {{"gps_inlier_threshold_m", o.gravity.gps_inlier_threshold_m},
                  {"min_num_cameras", o.gravity.min_num_cameras},
                  {"max_gps_sigma_deg", o.gravity.max_gps_sigma_deg},
                  {"min_gimbal_fraction", o.gravity.min_gimbal_fraction},
                  {"gimbal_outlier_deg", o.gravity.gimbal_outlier_deg},
                  {"max_gimbal_sigma_deg", o.gravity.max_gimbal_sigma_deg},
                  {"max_disagreement_deg", o.gravity.max_disagreement_deg}};
  j["fit_gps_prior"] = o.fit_gps_prior;
  j["gps"] = {{"inlier_threshold_m", o.gps.inlier_threshold_m},
              {"min_num_cameras", o.gps.min_num_cameras},
              {"min_inlier_fraction", o.gps.min_inlier_fraction},
              {"min_extent_m", o.gps.min_extent_m}};
  return j;
}

namespace {

using Clock = std::chrono::steady_clock;
double Seconds(Clock::time_point since) {
  return std::chrono::duration<double>(Clock::now() - since).count();
}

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
  j["level"] = {{"num_inliers", r.ground.num_inliers},
                {"num_points", r.ground.num_points},
                {"threshold", r.ground.threshold},
                {"rms_residual", r.ground.rms_residual},
                {"up_source", r.leveling.up_source},
                {"ground_slope_deg", r.leveling.ground_slope_deg},
                {"file", "level.json"}};
  if (r.gps_prior) {
    j["gps_prior"] = JsonFromGpsPriorReport(*r.gps_prior);
    j["gps_prior"]["enu_origin"]["height_datum"] = r.gps_altitude_source;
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

ReconstructReport RunReconstruction(const ReconstructOptions& options, const fs::path& images_dir,
                                    const fs::path& workspace, const ProgressCallback& progress) {
  const auto t_start = Clock::now();
  std::string error;
  if (!options.IsValid(&error)) throw UsageError("invalid reconstruct options: " + error);
  std::error_code ec;
  if (!fs::is_directory(images_dir, ec)) throw BadInput(images_dir.string(), "no such folder");

  ReconstructReport report;
  report.images_dir = fs::absolute(images_dir).lexically_normal().string();
  report.workspace = fs::absolute(workspace).lexically_normal().string();
  const fs::path ws(report.workspace);
  const fs::path images_abs(report.images_dir);

  // 1. The photos COLMAP may see.
  auto t = Clock::now();
  ReportProgress(progress, "scan", 0, 0, "checking photos");
  report.scan = ScanImageFolder(images_abs);
  report.num_files = static_cast<int>(report.scan.images.size() + report.scan.skipped.size());
  report.scan_time_s = Seconds(t);
  for (const auto& s : report.scan.skipped) {
    Warn(&report, "skipping " + (images_abs / s.name).string() + ": " + s.reason);
  }
  const int num_usable = static_cast<int>(report.scan.images.size());
  if (report.num_files == 0) throw BadInput(report.images_dir, "the folder holds no files");
  if (num_usable == 0) {
    throw BadInput(report.images_dir,
                   "no usable photos (" + SkippedList(report.scan.skipped) + ")");
  }
  if (num_usable < options.min_num_images) {
    throw BadInput(report.images_dir,
                   "only " + std::to_string(num_usable) + " usable photo(s), need at least " +
                       std::to_string(options.min_num_images) +
                       (report.scan.skipped.empty()
                            ? std::string()
                            : " (skipped: " + SkippedList(report.scan.skipped) + ")"));
  }
  ReportProgress(progress, "scan", num_usable, num_usable, "usable photos");

  // Photos grouped by size: COLMAP's single camera needs one size.
  std::map<std::pair<int, int>, std::vector<const ScannedImage*>> by_size;
  for (const auto& im : report.scan.images) by_size[{im.width, im.height}].push_back(&im);
  if (by_size.size() > 1) {
    std::string sizes;
    for (const auto& [size, ims] : by_size) {
      sizes += (sizes.empty() ? "" : ", ") + std::to_string(size.first) + "x" +
               std::to_string(size.second) + " (" + std::to_string(ims.size()) + ", e.g. " +
               ims.front()->name + ")";
    }
    if (options.mixed_sizes == MixedSizes::kError) {
      throw BadInput(report.images_dir, "photos of different sizes: " + sizes);
    }
    Warn(&report, "photos of different sizes, one camera per size: " + sizes);
  }
  int num_with_gps = 0;
  for (const auto& im : report.scan.images) num_with_gps += im.metadata.gps.has_value();

  // 2. COLMAP, from a clean state.
  const fs::path colmap_dir = ws / "colmap";
  const fs::path logs = ws / "logs";
  fs::create_directories(ws, ec);
  if (ec) throw BadInput(ws.string(), "cannot create the workspace: " + ec.message());
  FreshDirectory(colmap_dir);
  fs::create_directories(logs, ec);
  const std::string database = (colmap_dir / "database.db").string();
  const std::string& colmap = options.colmap_executable;

  int group = 0;
  int64_t extracted_before = 0;
  for (const auto& [size, ims] : by_size) {
    const fs::path list = colmap_dir / ("image_list" +
                                        (by_size.size() > 1 ? "_" + std::to_string(group) : "") +
                                        ".txt");
    std::string text;
    for (const auto* im : ims) text += im->name + "\n";
    WriteFileAtomic(list, text);
    std::vector<std::string> argv = {colmap, "feature_extractor",
                                     "--database_path", database,
                                     "--image_path", images_abs.string(),
                                     "--image_list_path", list.string(),
                                     "--ImageReader.camera_model", options.camera_model,
                                     "--SiftExtraction.use_gpu", "0",
                                     "--SiftExtraction.num_threads", Threads(options.num_threads),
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
    const std::string log =
        (logs / ("extract" + (by_size.size() > 1 ? "_" + std::to_string(group) : "") + ".log"))
            .string();
    // Progress over all groups.
    const int64_t offset = extracted_before;
    ProgressCallback group_progress = [&, offset](const ProgressEvent& e) {
      ReportProgress(progress, "extract", offset + e.done, num_usable, e.message);
    };
    report.stages.push_back(RunColmapStage("extract", argv, log, num_usable, group_progress));
    extracted_before += static_cast<int64_t>(ims.size());
    ++group;
  }
  report.num_cameras = options.single_camera ? static_cast<int>(by_size.size()) : num_usable;

  report.matcher = options.ResolveMatcher(num_usable, num_with_gps);
  {
    std::vector<std::string> argv = {colmap, "", "--database_path", database,
                                     "--SiftMatching.use_gpu", "0",
                                     "--SiftMatching.num_threads", Threads(options.num_threads)};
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
        total = num_usable;
        break;
      case MatcherType::kSpatial:
        argv[1] = "spatial_matcher";
        argv.insert(argv.end(), {"--SpatialMatching.is_gps", "1", "--SpatialMatching.ignore_z",
                                 "1", "--SpatialMatching.max_num_neighbors",
                                 std::to_string(options.spatial_max_neighbors),
                                 "--SpatialMatching.max_distance",
                                 std::to_string(options.spatial_max_distance_m)});
        total = num_usable;
        break;
    }
    report.stages.push_back(
        RunColmapStage("match", argv, (logs / "match.log").string(), total, progress));
  }
  const fs::path sparse = colmap_dir / "sparse";
  fs::create_directories(sparse, ec);
  {
    std::vector<std::string> argv = {colmap, "mapper", "--database_path", database,
                                     "--image_path", images_abs.string(),
                                     "--output_path", sparse.string(),
                                     "--Mapper.num_threads", Threads(options.num_threads)};
    report.stages.push_back(
        RunColmapStage("map", argv, (logs / "map.log").string(), num_usable, progress));
  }
  for (const auto& s : report.stages) {
    report.colmap_time_s += s.time_s;
    report.colmap_cpu_time_s += s.cpu_time_s;
  }

  // 3. The models COLMAP made; keep the largest.
  t = Clock::now();
  std::vector<fs::path> model_dirs;
  for (fs::directory_iterator it(sparse, ec), end; !ec && it != end; it.increment(ec)) {
    if (it->is_directory() && (fs::exists(it->path() / "cameras.bin") ||
                               fs::exists(it->path() / "cameras.txt"))) {
      model_dirs.push_back(it->path());
    }
  }
  std::sort(model_dirs.begin(), model_dirs.end());
  const std::string map_log = (logs / "map.log").string();
  if (model_dirs.empty()) {
    throw NoAnswer("COLMAP made no model from " + std::to_string(num_usable) +
                   " photos (too little overlap or texture?); see " + map_log);
  }
  ColmapModel model;
  for (size_t i = 0; i < model_dirs.size(); ++i) {
    ColmapModel m = ReadColmapModel(model_dirs[i]);
    report.models.push_back({model_dirs[i].string(), static_cast<int>(m.images.size()),
                             static_cast<int>(m.points.size()), m.NumObservations()});
    if (report.chosen_model < 0 ||
        m.images.size() > model.images.size() ||
        (m.images.size() == model.images.size() && m.points.size() > model.points.size())) {
      report.chosen_model = static_cast<int>(i);
      model = std::move(m);
    }
  }
  if (report.models.size() > 1) {
    std::string others;
    for (size_t i = 0; i < report.models.size(); ++i) {
      if (static_cast<int>(i) == report.chosen_model) continue;
      others += (others.empty() ? "" : ", ") + std::to_string(report.models[i].num_images) +
                " photos";
    }
    if (!options.keep_largest_model) {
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
  if (num_registered < 3 || num_registered < options.min_registered_fraction * num_usable) {
    throw NoAnswer("COLMAP registered only " + std::to_string(num_registered) + " of " +
                   std::to_string(num_usable) + " photos; see " + map_log);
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
  fs::remove(ws / "level.json", ec);
  fs::remove_all(ws / "model_leveled", ec);
  WriteColmapModelFolderAtomic(model, ws / "model");
  report.model_io_time_s += Seconds(t);

  // 4. Ground plane, gravity and levelling.
  t = Clock::now();
  ReportProgress(progress, "level", 0, 1, "ground plane");
  std::vector<Eigen::Vector3d> points, centers, axes;
  points.reserve(model.points.size());
  for (const auto& p : model.points) points.push_back(p.xyz);
  for (const auto& im : model.images) {
    centers.push_back(im.ProjectionCenter());
    axes.push_back(im.cam_from_world.rotation.conjugate() * Eigen::Vector3d::UnitZ());
  }
  report.ground = FitGroundPlane(points, centers, axes, options.ground);
  if (!report.ground.success) {
    throw NoAnswer("no ground plane in the model: " + report.ground.reason);
  }
  std::map<std::string, const ImageMetadata*> meta;
  for (const auto& im : report.scan.images) meta[im.name] = &im.metadata;
  auto metadata_of = [&](const std::string& name) -> const ImageMetadata* {
    auto it = meta.find(name);
    return it == meta.end() ? nullptr : it->second;
  };
  // The heights of the GPS fixes: DJI's barometric relative altitude (steadier
  // than GPS height) when every registered photo with GPS has it.
  bool any_gps = false, all_alt = true, all_rel = true;
  for (const auto& im : model.images) {
    const ImageMetadata* m = metadata_of(im.name);
    if (!m || !m->gps) continue;
    any_gps = true;
    all_alt = all_alt && m->gps->altitude_m.has_value();
    all_rel = all_rel && m->relative_altitude_m.has_value();
  }
  report.gps_altitude_source = !any_gps ? "none"
                               : all_rel ? "dji_relative_altitude"
                               : all_alt ? "exif_gps_altitude"
                                         : "none";
  // Registered cameras with GPS: model centres and (lat, lon, height).
  std::vector<Eigen::Vector3d> gps_centers_model, gps_lla;
  std::vector<int> gps_image_index;
  for (size_t i = 0; i < model.images.size(); ++i) {
    const ImageMetadata* m = metadata_of(model.images[i].name);
    if (!m || !m->gps) continue;
    const double alt = all_rel ? *m->relative_altitude_m : (all_alt ? *m->gps->altitude_m : 0.0);
    gps_centers_model.push_back(centers[i]);
    gps_lla.emplace_back(m->gps->latitude_deg, m->gps->longitude_deg, alt);
    gps_image_index.push_back(static_cast<int>(i));
  }
  GravityEstimate gps_gravity;
  gps_gravity.source = "gps_vertical";
  if (report.gps_altitude_source == "none") {
    gps_gravity.reason = any_gps ? "GPS without heights" : "no GPS on the registered photos";
  } else {
    gps_gravity = GravityFromGps(gps_centers_model, gps_lla, options.gravity);
  }
  std::vector<GimbalObservation> gimbal;
  for (const auto& im : model.images) {
    const ImageMetadata* m = metadata_of(im.name);
    if (!m || !m->gimbal_pitch_deg || !m->gimbal_roll_deg) continue;
    gimbal.push_back({im.cam_from_world.rotation, *m->gimbal_pitch_deg, *m->gimbal_roll_deg});
  }
  const GravityEstimate gimbal_gravity =
      GravityFromGimbal(gimbal, static_cast<int>(model.images.size()), options.gravity);
  std::vector<Eigen::Vector3d> ground_points;
  for (size_t i = 0; i < points.size(); ++i) {
    if (report.ground.inlier_mask[i]) ground_points.push_back(points[i]);
  }
  report.leveling = ChooseLeveling(report.ground, ground_points, gps_gravity, gimbal_gravity,
                                   options.level_up, options.gravity);
  report.ground_time_s = Seconds(t);
  if (!report.leveling.success) throw NoAnswer("no levelled frame: " + report.leveling.reason);
  for (const auto& w : report.leveling.warnings) Warn(&report, w);
  ColmapModel leveled = model;
  leveled.Transform(report.leveling.leveled_from_model);
  ReportProgress(progress, "level", 1, 1, "up from " + report.leveling.up_source);

  // 5. The GPS prior (on the levelled cameras).
  t = Clock::now();
  if (options.fit_gps_prior && !gps_lla.empty()) {
    std::vector<Eigen::Vector3d> src;
    for (int i : gps_image_index) src.push_back(leveled.images[i].ProjectionCenter());
    GpsPriorReport gps = FitGpsPrior(src, gps_lla, options.gps);
    if (!gps.success) Warn(&report, "no GPS prior: " + gps.reason);
    report.gps_prior = gps;
  }
  report.gps_time_s = Seconds(t);

  // 6. Outputs: the levelled model first, then level.json (its presence
  // means the levelled model is complete), then the report.
  t = Clock::now();
  WriteColmapModelFolderAtomic(leveled, ws / "model_leveled");
  report.model_io_time_s += Seconds(t);
  WriteJsonFileAtomic(ws / "level.json", JsonFromLevel(report, options));
  report.total_time_s = Seconds(t_start);
  WriteJsonFileAtomic(ws / "reconstruct.json", JsonFromReconstructReport(report, options));
  return report;
}

}  // namespace geoalign
