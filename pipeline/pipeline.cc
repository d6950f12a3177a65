#include "pipeline/pipeline.h"

#include <cmath>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/cancel.h"
#include "core/log.h"
#include "core/nadir_view.h"
#include "core/timer.h"
#include "core/workspace_lock.h"
#include "georef/crs.h"
#include "georef/dem.h"
#include "georef/raster.h"
#include "pipeline/batch.h"
#include "pipeline/manifest.h"
#include "pipeline/pipeline_stages.h"
#include "pipeline/report.h"
#include "pipeline/splats_input.h"

namespace geoalign {

namespace fs = std::filesystem;

bool PipelineOptions::IsValid(std::string* error) const {
  if (!reconstruct.IsValid(error)) return false;
  if (!registration.IsValid(error)) return false;
  if (render_long_side < 64 || render_long_side > 16384) {
    return *error = "render long side must be in 64..16384 pixels", false;
  }
  if (render_follow_scale != 0 &&
      !(render_follow_min_scale > 0 && render_follow_min_scale < render_follow_scale &&
        render_follow_scale < render_follow_max_scale)) {
    return *error =
               "render follow scales must be 0 (off) or 0 < min < scale < max satellite pixels "
               "per render pixel",
           false;
  }
  if (!(render_follow_min_long_side >= 64 &&
        render_follow_min_long_side <= render_follow_max_long_side &&
        render_follow_max_long_side <= 16384)) {
    return *error = "render follow long sides must satisfy 64 <= min <= max <= 16384", false;
  }
  if (render_source != "auto" && render_source != "true_ortho" && render_source != "points") {
    return *error = "render source must be auto, true_ortho or points", false;
  }
  if (!(gps_yaw_tolerance_deg > 0 && gps_yaw_tolerance_deg <= 180)) {
    return *error = "GPS heading tolerance must be in (0, 180]", false;
  }
  if (!(gps_radius_floor_m > 0)) return *error = "GPS radius floor must be > 0", false;
  if (prior_lat.has_value() != prior_lon.has_value()) {
    return *error = "--prior-lat and --prior-lon go together", false;
  }
  if (prior_lat && (std::abs(*prior_lat) > 90 || std::abs(*prior_lon) > 180)) {
    return *error = "prior latitude/longitude out of range", false;
  }
  // Bounded (half the Earth's circumference) so that it converts to pixels safely.
  if (!(prior_radius_m > 0 && prior_radius_m <= 2e7)) {
    return *error = "--prior-radius-m must be in (0, 2e7] metres", false;
  }
  if (!(registration.min_confidence >= 0 && registration.min_confidence <= 1)) {
    return *error = "--min-confidence must be in 0..1", false;
  }
  if (epsg < 0) return *error = "--epsg must be a positive EPSG code", false;
  if (epsg > 0) {
    try {
      const CrsTransform crs(epsg);
    } catch (const std::invalid_argument& e) {
      return *error = std::string("--epsg: ") + e.what(), false;
    }
  }
  if (ground_height_m && !std::isfinite(*ground_height_m)) {
    return *error = "--ground-height must be a finite number of metres", false;
  }
  if (!dem.empty() && ground_height_m) {
    return *error = "--ground-height and --dem are two vertical references: give one", false;
  }
  DemOptions dem_options;
  dem_options.vertical = dem_vertical;
  std::string why;
  if (!dem_options.IsValid(&why)) return *error = "--dem-vertical: " + why, false;
  if (!GeorefOptionsFor(*this).IsValid(&why)) return *error = "georef: " + why, false;
  return true;
}

Json JsonFromPipelineOptions(const PipelineOptions& o, bool with_reconstruct) {
  Json j;
  if (with_reconstruct) j["reconstruct"] = JsonFromReconstructOptions(o.reconstruct);
  j["render"] = RenderStageOptionsJson(o);
  j["register"] = RegisterStageOptionsJson(o);
  j["register"]["gps_yaw_tolerance_deg"] = o.gps_yaw_tolerance_deg;
  j["register"]["gps_radius_floor_m"] = o.gps_radius_floor_m;
  j["georef"] = JsonFromGeorefOptions(GeorefOptionsFor(o));
  j["georef"]["dem"] = o.dem;
  j["georef"]["dem_vertical"] = o.dem_vertical;
  j["force"] = o.force;
  j["num_threads"] = o.num_threads;
  return j;
}

namespace {

const char* const kStages[] = {"reconstruct", "render", "register", "georef", "locate", "export"};

// Whether WS/nadir.json says the render was of a splat model (then the export writes them).
bool RenderWasOfSplats(const fs::path& ws) {
  std::error_code ec;
  if (!fs::exists(ws / "nadir.json", ec)) return false;
  try {
    std::string source;
    ReadNadirViewJson((ws / "nadir.json").string(), nullptr, &source);
    return source == "splats";
  } catch (const std::exception&) {
    return false;
  }
}

std::vector<fs::path> StageOutputs(const fs::path& ws, const std::string& stage) {
  if (stage == "reconstruct") {
    return {ws / "model_leveled", ws / "level.json", ws / "reconstruct.json"};
  }
  if (stage == "render") return {ws / "nadir.png", ws / "nadir.json"};
  if (stage == "register") return {ws / "register.json"};
  if (stage == "georef") return {ws / "georef.json"};
  if (stage == "locate") return {ws / "locate"};
  if (stage == "export") return ExportOutputs(ws / "outputs", RenderWasOfSplats(ws));
  return {};
}

// Removes the outputs of `stage` and of every stage after it.
void RemoveOutputsFrom(const fs::path& ws, const std::string& stage) {
  bool on = false;
  for (const char* s : kStages) {
    if (stage == s) on = true;
    if (!on) continue;
    for (const auto& p : StageOutputs(ws, s)) {
      std::error_code ec;
      fs::remove_all(p, ec);
    }
    // The report's pictures of the stage: an earlier success's must not
    // stay beside a later failure's report.
    std::error_code ec;
    if (std::string(s) == "render") fs::remove(ws / "outputs" / "nadir.jpg", ec);
    if (std::string(s) == "export") {
      for (const auto& p : ExportOutputs(ws / "outputs", true)) fs::remove(p, ec);
    }
    if (std::string(s) == "register") {
      fs::remove(ws / "register.overlay.jpg", ec);
      fs::remove(ws / "outputs" / "overlay.jpg", ec);
      fs::remove(ws / "outputs" / "map.jpg", ec);
    }
  }
}

std::vector<fs::path> PhotoFiles(const fs::path& dir) {
  std::vector<fs::path> files;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    if (e.is_regular_file(ec) && IsPhotoFileName(e.path())) files.push_back(e.path());
  }
  return files;
}

class StageRunner {
 public:
  StageRunner(const PipelineOptions& options, const fs::path& ws, RunReport* report)
      : ws_(ws), manifest_(ws), report_(report) {
    if (options.force) manifest_.Clear();
  }

  // Runs `fn` unless the stage is up to date. `inputs` describes the stage's
  // own inputs; the fingerprint chains the previous stage's, so any upstream
  // change reruns everything after it.
  template <typename Fn>
  void Run(const std::string& stage, const std::string& inputs, const Json& stage_options,
           Fn&& fn) {
    const std::string fp =
        FingerprintOf(previous_ + "|" + stage + "|" + inputs + "|" + stage_options.dump());
    previous_ = fp;
    Json entry = {{"stage", stage}};
    if (manifest_.IsUpToDate(stage, fp, StageOutputs(ws_, stage)) && OutputsConsistent(stage)) {
      const StageRecord* r = manifest_.Find(stage);
      entry["status"] = "skipped (up to date)";
      entry["time_s"] = r->time_s;
      entry["figures"] = r->figures;
      report_->stages.push_back(entry);
      return;
    }
    // A safe point: nothing of this stage is removed or started yet.
    ThrowIfInterrupted("before the " + stage + " stage");
    RemoveOutputsFrom(ws_, stage);
    // The later stages' outputs are gone: the manifest must not call them done.
    bool later = false;
    for (const char* s : kStages) {
      if (later) manifest_.Forget(s);
      if (stage == s) later = true;
    }
    manifest_.MarkRunning(stage, fp, stage_options);
    const Stopwatch watch;
    auto elapsed = [&] { return watch.Seconds(); };
    try {
      Json figures = fn();
      manifest_.MarkDone(stage, elapsed(), figures);
      entry["status"] = "done";
      entry["time_s"] = elapsed();
      entry["figures"] = figures;
      report_->stages.push_back(entry);
    } catch (const std::exception& e) {
      manifest_.MarkFailed(stage, elapsed(), e.what());
      entry["status"] = "failed";
      entry["time_s"] = elapsed();
      entry["reason"] = e.what();
      report_->stages.push_back(entry);
      throw;
    }
  }

 private:
  // The render's two files are one render's (a process killed between their
  // writes, or between the register stage's two renames, leaves a PNG of one
  // render beside the JSON of another): else the stage is redone.
  bool OutputsConsistent(const std::string& stage) {
    if (stage != "render") return true;
    std::string why;
    try {
      if (NadirImageMatches(ReadJsonFile(ws_ / "nadir.json"), (ws_ / "nadir.png").string(), &why))
        return true;
    } catch (const std::exception& e) {
      why = e.what();
    }
    const std::string w = "nadir.png is not the render nadir.json describes (" + why +
                          "): the render stage is redone";
    LogWarning(w);
    report_->warnings.push_back(w);
    return false;
  }

  fs::path ws_;
  Manifest manifest_;
  RunReport* report_;
  std::string previous_;
};

void RunGeorefStages(const PipelineOptions& o, const fs::path& satellite, const fs::path& ws,
                     const ProgressCallback& progress, StageRunner* runner) {
  // A splat model is an input of the render: its content, not only its name.
  const std::string splats = SplatsForWorkspace(o.splats, ws);
  runner->Run("render",
              splats.empty() ? "" : FingerprintOfFiles({splats}) + fs::absolute(splats).string(),
              RenderStageOptionsJson(o), [&] { return RunRenderStage(o, ws, progress); });
  runner->Run("register", FingerprintOfFiles({satellite}) + fs::absolute(satellite).string(),
              RegisterStageOptionsJson(o),
              [&] { return RunRegisterStage(o, satellite, ws, progress); });
  runner->Run(
      "georef", o.dem.empty() ? "" : FingerprintOfFiles({o.dem}) + fs::absolute(o.dem).string(),
      GeorefStageOptionsJson(o), [&] { return RunGeorefStage(o, satellite, ws, progress); });
}

PipelineResult Finish(const PipelineOptions& o, const fs::path& satellite, const fs::path& ws,
                      RunReport* report, ExitCode code, const std::string& reason) {
  PipelineResult result;
  result.code = code;
  result.status =
      code == ExitCode::kOk ? "ok" : (code == ExitCode::kNoAnswer ? "rejected" : "failed");
  if (code == ExitCode::kInterrupted || code == ExitCode::kTerminated)
    result.status = "interrupted";
  result.reason = reason;
  report->status = result.status;
  report->reason = reason;
  try {
    CompleteRunReport(o, satellite, ws, report);
  } catch (const std::exception& e) {
    report->warnings.push_back(std::string("report incomplete: ") + e.what());
  }
  try {
    WriteRunReport(ws / "outputs", *report);
    result.report_html = ws / "outputs" / "report.html";
  } catch (const std::exception& e) {
    // A report that cannot be written (a full disk) must not leave the last
    // run's report behind as if it were this one's; the stages' own outputs
    // are complete (each was written atomically), and a rerun skips to the report.
    std::error_code ec;
    for (const char* f : {"report.html", "report.json"}) fs::remove(ws / "outputs" / f, ec);
    if (result.code == ExitCode::kOk) {
      result.code = ExitCode::kBadInput;
      result.status = "failed";
      result.reason = std::string("cannot write the report: ") + e.what();
    } else {
      LogWarning(std::string("could not write the report: ") + e.what());
    }
  }
  return result;
}

ExitCode InterruptedExitCode() {
  return InterruptExitCode() == static_cast<int>(ExitCode::kTerminated) ? ExitCode::kTerminated
                                                                        : ExitCode::kInterrupted;
}

// The reconstruction failed (exit 4): every photo located on its own instead
// (a "locate" stage entry in the report), then the run still ends with exit 4
// and a reason that says what was written: never an SfM georeference.
void LocateWithoutReconstruction(const PipelineOptions& o, const fs::path& images_dir,
                                 const fs::path& satellite, const fs::path& ws,
                                 const ProgressCallback& progress, const std::string& why,
                                 RunReport* report) {
  Json entry = {{"stage", "locate"}, {"mode", "every photo (the reconstruction failed)"}};
  const Stopwatch watch;
  Json figures;
  try {
    figures = LocateEveryPhoto(o, images_dir, satellite, ws, progress);
  } catch (const std::exception& e) {
    entry["status"] = "failed";
    entry["time_s"] = watch.Seconds();
    entry["reason"] = e.what();
    report->stages.push_back(entry);
    throw NoAnswer(why + "; locating the photos on their own failed too: " + e.what());
  }
  entry["status"] = "done";
  entry["time_s"] = watch.Seconds();
  entry["figures"] = figures;
  report->stages.push_back(entry);
  const int ok = figures.value("cameras", 0);
  if (ok == 0) throw NoAnswer(why + "; no photo could be located on its own either");
  throw NoAnswer(why + "; no SfM georeference: " + std::to_string(ok) + " of " +
                 std::to_string(figures.value("photos_located", 0)) +
                 " photos located on their own (outputs/cameras.csv, source photo)");
}

template <typename Body>
PipelineResult Guarded(const PipelineOptions& o, bool with_reconstruct, const fs::path& satellite,
                       const fs::path& ws, Body&& body) {
  std::string error;
  if (!o.IsValid(&error)) throw UsageError(error);
  RunReport report;
  report.options = JsonFromPipelineOptions(o, with_reconstruct);
  std::error_code ec;
  fs::create_directories(ws, ec);
  if (ec) throw BadInput(ws.string(), "cannot create workspace: " + ec.message());
  // One writer per workspace; a refusal throws (exit 3) before anything is written.
  const WorkspaceLock lock(ws, with_reconstruct ? "run" : "georef");
  if (!lock.took_over().empty()) {
    const std::string w =
        "took over a stale workspace lock (" + lock.took_over() + "): its process is gone";
    LogWarning(w);
    report.warnings.push_back(w);
  }
  // A failure caused by an interruption (a child process stopped) is the interruption.
  auto finish_error = [&](ExitCode code, const std::string& reason) {
    if (InterruptRequested()) {
      const Interrupted stop("while " + reason);
      return Finish(o, satellite, ws, &report, InterruptedExitCode(), stop.what());
    }
    return Finish(o, satellite, ws, &report, code, reason);
  };
  try {
    body(&report);
  } catch (const Interrupted& e) {
    return Finish(o, satellite, ws, &report, InterruptedExitCode(), e.what());
  } catch (const Error& e) {
    if (e.code() == ExitCode::kUsage) throw;
    return finish_error(e.code(), e.what());
  } catch (const std::bad_alloc&) {
    return finish_error(ExitCode::kInternal, "out of memory");
  } catch (const std::exception& e) {
    return finish_error(ExitCode::kInternal, std::string("internal: ") + e.what());
  }
  return Finish(o, satellite, ws, &report, ExitCode::kOk, "");
}

}  // namespace

PipelineResult RunWholePipeline(const PipelineOptions& o, const fs::path& images_dir,
                                const fs::path& satellite, const fs::path& ws,
                                const ProgressCallback& progress) {
  return Guarded(o, /*with_reconstruct=*/true, satellite, ws, [&](RunReport* report) {
    // The satellite raster checked before any COLMAP minutes are spent: a
    // raster GDAL cannot read, one without a geotransform or CRS, or one that
    // does not cover the photos' GPS, is exit 3 naming it.
    const std::unique_ptr<GeoRaster> raster = GeoRaster::Open(satellite.string());
    if (o.use_gps_prior) {
      CheckSatelliteCoversPhotos(*raster, GpsOfPhotos(PhotoFiles(images_dir)), &report->warnings);
    }
    StageRunner runner(o, ws, report);
    // Canonical, so that the same photos reached through a link are the same input.
    const fs::path images = fs::weakly_canonical(images_dir);
    bool reconstruction_failed = false;
    try {
      runner.Run("reconstruct", FingerprintOfFiles(PhotoFiles(images)) + images.string(),
                 JsonFromReconstructOptions(o.reconstruct), [&] {
                   const ReconstructReport r =
                       ReconstructWorkspace(o.reconstruct, images_dir, ws, progress);
                   reconstruction_failed = r.status == ReconstructStatus::kFailed;
                   ThrowIfFailed(r);
                   return ReconstructStageFigures(r);
                 });
    } catch (const Error& e) {
      if (!reconstruction_failed || InterruptRequested()) throw;
      LocateWithoutReconstruction(o, images_dir, satellite, ws, progress, e.what(), report);
    }
    RunGeorefStages(o, satellite, ws, progress, &runner);
    runner.Run(
        "locate",
        FingerprintOfFiles({ws / "model_leveled" / "images.bin"}) +
            (o.dem.empty() ? "" : FingerprintOfFiles({o.dem}) + fs::absolute(o.dem).string()),
        LocateStageOptionsJson(o), [&] { return RunLocateStage(o, satellite, ws, progress); });
    runner.Run("export", "", Json::object(),
               [&] { return RunExportStage(o, satellite, ws, progress); });
  });
}

PipelineResult RunGeorefPipeline(const PipelineOptions& o, const fs::path& satellite,
                                 const fs::path& ws, const ProgressCallback& progress) {
  return Guarded(o, /*with_reconstruct=*/false, satellite, ws, [&](RunReport* report) {
    // Checked before the render (exit 3 naming it), and against the GPS the
    // reconstruction used.
    const std::unique_ptr<GeoRaster> raster = GeoRaster::Open(satellite.string());
    if (o.use_gps_prior) CheckSatelliteCoversPhotos(*raster, GpsOfWorkspace(ws), &report->warnings);
    StageRunner runner(o, ws, report);
    // The reconstruction is an input here: fingerprint what it left.
    runner.Run("inputs",
               FingerprintOfFiles({ws / "level.json", ws / "reconstruct.json",
                                   ws / "model_leveled" / "images.bin",
                                   ws / "model_leveled" / "points3D.bin"}),
               Json::object(), [] { return Json::object(); });
    RunGeorefStages(o, satellite, ws, progress, &runner);
  });
}

}  // namespace geoalign
