#pragma once
// Flags shared by `run`, `georef` and (through `run`) `batch`.

#include <CLI/CLI.hpp>

#include "pipeline/pipeline.h"

namespace geoalign {

struct PipelineFlags {
  std::string matcher = "auto";
  std::string level_up = "auto";
  std::string features = "rootsift";
  bool no_gps_prior = false;
  bool no_dem_tilt = false;
  bool no_dense_search = false;
  double prior_lat = 0, prior_lon = 0;
  double ground_height = 0;
  std::string index_cache;  // --index-cache (AddPipelineFlags sets the default)
  bool no_index_cache = false;
};

void AddPipelineFlags(CLI::App* app, PipelineOptions* options, PipelineFlags* flags,
                      bool with_reconstruct);
// Completes `options` from the parsed flags; throws UsageError.
void ApplyPipelineFlags(const CLI::App& app, const PipelineFlags& flags, int threads,
                        PipelineOptions* options);
// Prints the outcome line and returns the exit code.
int ReportPipelineResult(const PipelineResult& result);

}  // namespace geoalign
