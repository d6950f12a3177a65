#pragma once
// Batch processing of a survey folder: one flight per subfolder holding
// photos, each run as its own `geoalign run` child process so that one
// flight's failure (or crash) never stops the rest.

#include <filesystem>
#include <string>
#include <vector>

#include "core/error.h"
#include "core/json_io.h"
#include "core/progress.h"

namespace geoalign {

struct BatchOptions {
  std::string satellite;              // raster for every flight
  int jobs = 1;                       // flights side by side
  std::vector<std::string> run_args;  // extra flags for each `run` (e.g. --force)
  std::string executable;             // the geoalign binary; empty = this process's

  bool IsValid(std::string* error) const;
};

struct Flight {
  std::string name;                  // subfolder name
  std::filesystem::path images_dir;  // where its photos are
};

struct FlightResult {
  Flight flight;
  std::filesystem::path workspace;
  std::string status = "failed";  // "ok" | "rejected" | "failed"
  int exit_code = 1;
  std::string reason;
  double time_s = 0;
  Json figures = Json::object();  // from the flight's outputs/report.json when present
};

struct BatchReport {
  std::vector<FlightResult> flights;
  ExitCode exit_code = ExitCode::kOk;  // the most serious of the flights'
  double time_s = 0;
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
std::string BatchSummaryHtml(const BatchReport& report);

}  // namespace geoalign
