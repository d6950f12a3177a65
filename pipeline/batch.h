#pragma once
// Batch processing of a survey folder: one flight per subfolder holding
// photos, each run as its own `geoalign run` child process so that one
// flight's failure (or crash) never stops the rest. This file is the local
// engine and what both engines share (the flights, the per-flight record,
// the summary); batch_slurm.h is the Slurm engine.

#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/error.h"
#include "core/json_io.h"
#include "core/progress.h"

namespace geoalign {

struct BatchOptions {
  std::string satellite;  // raster for every flight
  int jobs = 1;           // flights side by side (local engine)
  // Cores for the whole batch (0 = all of this machine's): with jobs > 1 each
  // flight's `run` gets max(1, cores / jobs) (COLMAP and OpenMP threads), with
  // one job `run --threads threads`.
  int threads = 0;
  // Rerun flights already done (ok or rejected), and every stage of them
  // (`run --force`). Without it a rerun skips them.
  bool force = false;
  std::vector<std::string> run_args;  // extra flags for each `run`
  std::string executable;             // the geoalign binary; empty = this process's

  bool IsValid(std::string* error) const;
};

struct Flight {
  std::string name;                  // subfolder name
  std::filesystem::path images_dir;  // where its photos are
  // Why the flight cannot be run (a symbolic-link loop, a folder that cannot
  // be listed, a name that is one of the batch's own outputs); empty when it can.
  // The batch records it failed (exit 3) with this reason instead of running it.
  std::string problem;
};

struct FlightResult {
  Flight flight;
  std::filesystem::path workspace;
  std::string status =
      "failed";  // "ok" | "rejected" | "failed" (| "pending" | "running" mid-batch)
  int exit_code = 1;
  std::string reason;
  double time_s = 0;
  Json figures = Json::object();  // from the flight's outputs/report.json when present
  std::string job_id;             // Slurm engine: ARRAY_TASK (e.g. "12_0"); empty locally
  bool skipped = false;           // done by an earlier batch; not run again
};

struct BatchReport {
  std::string engine = "local";  // "local" | "slurm"
  std::vector<FlightResult> flights;
  ExitCode exit_code = ExitCode::kOk;  // the most serious of the flights'
  double time_s = 0;
  std::string array_job_id;    // Slurm engine
  std::string summary_job_id;  // Slurm engine
  std::string satellite;       // the raster of every flight (summary.html's map); may be empty
};

// summary.html's map: an overview of the satellite (OUT/summary-satellite.jpg)
// and each flight's footprint (outputs/footprint.geojson) in the raster's pixels.
struct BatchSummaryMap {
  std::string image;          // the overview, relative to summary.html; empty = no map
  int width = 0, height = 0;  // the overview's pixels
  double scale = 1;           // overview pixels per raster pixel
  // Per flight (report.flights' order), the footprint ring in raster pixels
  // (corner convention); empty for a flight without one (not ok).
  std::vector<std::vector<Eigen::Vector2d>> footprints;
  std::string error;  // why there is no map (the raster cannot be read)
};

// Subfolders (sorted by name) holding photos directly or in an `images/`
// folder. Photos: .jpg .jpeg .png .tif .tiff (any case).
std::vector<Flight> FindFlights(const std::filesystem::path& survey_dir);
bool IsPhotoFileName(const std::filesystem::path& path);

// Runs every flight; writes OUT/summary.json and OUT/summary.html after each
// flight finishes, so an interrupted batch still leaves a summary.
BatchReport RunBatch(const BatchOptions& options, const std::filesystem::path& survey_dir,
                     const std::filesystem::path& out_dir, const ProgressCallback& progress);

Json BatchSummaryJson(const BatchReport& report);
// Writes OUT/summary-satellite.jpg (report.satellite downsampled to at most
// max_side pixels; made again only when the raster changes) and reads the
// ok flights' footprints. No map when report.satellite is empty; `error`
// says why when the raster cannot be read.
BatchSummaryMap MakeBatchSummaryMap(const std::filesystem::path& out_dir, const BatchReport& report,
                                    int max_side = 1600);
// The page: the map (when `map` has one) and a table of the flights (status,
// photos, error estimate, time, reason, overlay), each linked to its report.
std::string BatchSummaryHtml(const BatchReport& report, const BatchSummaryMap& map = {});
// summary.json and summary.html (with its map).
void WriteBatchSummary(const std::filesystem::path& out_dir, const BatchReport& report);

// --- What both engines share -------------------------------------------

// Threads for each flight's `run` when `jobs` run at once on `threads` cores
// (0 = this machine's): max(1, cores / jobs).
int ThreadsPerFlight(int threads, int jobs);

// Runs one flight's `geoalign run --threads THREADS` (0 = all cores) child in
// `workspace` (its output in
// WORKSPACE/run.log) and returns its status, exit code, reason and figures.
// `on_progress` gets the child's progress lines as "stage done/total".
FlightResult RunFlight(const BatchOptions& options, const Flight& flight,
                       const std::filesystem::path& workspace, const std::string& executable,
                       int threads, const std::function<void(const std::string&)>& on_progress);

// The per-flight record WORKSPACE/batch-flight.json: the result of the
// flight's last batch run and the raster it ran with. Written atomically.
void WriteFlightRecord(const FlightResult& result, const std::string& satellite);
// The record, when present and readable.
std::optional<FlightResult> ReadFlightRecord(const Flight& flight,
                                             const std::filesystem::path& workspace,
                                             std::string* satellite);
// An earlier result for this flight that a rerun keeps instead of running it
// again: ok or rejected, on the same raster, unless options.force.
std::optional<FlightResult> DoneEarlier(const BatchOptions& options, const Flight& flight,
                                        const std::filesystem::path& workspace);

// "ok" (0), "rejected" (4) or "failed" (anything else), and the code's enum.
std::string StatusForExitCode(int code);
ExitCode ExitCodeFromInt(int code);
// Sets report->exit_code to the most serious of its flights' codes.
void SetBatchExitCode(BatchReport* report);

}  // namespace geoalign
