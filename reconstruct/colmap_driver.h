#pragma once
// Runs COLMAP 3.8's CLI stages as child processes (argument vectors, no
// shell; core/subprocess.h), each with its full output in a log file and its
// progress parsed into the progress callback. CPU only.

#include <optional>
#include <string>
#include <vector>

#include "core/progress.h"

namespace geoalign {

// What one COLMAP stage did.
struct ColmapStageReport {
  std::string stage;  // "extract", "match", "map"
  std::vector<std::string> argv;
  std::string log_path;
  double time_s = 0.0;      // wall clock
  double cpu_time_s = 0.0;  // user + system CPU of the child (independent of other load)
  int exit_code = 0;
  int64_t progress_done = 0;  // images extracted / pairs (or images) matched / images registered
};

// Parses one line of COLMAP output into progress (done, total); nullopt when
// the line carries none. Exposed for tests.
//   feature_extractor: "Processed file [i/N]"
//   exhaustive_matcher: "Matching block [a/A, b/B]"  -> ((a-1)*B + b, A*B)
//   sequential/spatial matchers: "Matching image [i/N]"
//   mapper: "Registering image #ID (k)"               -> (k, 0)
struct ColmapProgress {
  int64_t done = 0;
  int64_t total = 0;
};
std::optional<ColmapProgress> ParseColmapProgressLine(const std::string& line);

// Runs `argv` (argv[0] = the colmap executable, argv[1] = the command) and
// writes its output to `log_path` (replaced). Progress goes to `progress` as
// stage `stage`, with `total_hint` when the line has no total (mapper).
// Throws Error(kNoAnswer) with the log's last lines when COLMAP fails or is
// interrupted, Error(kBadInput) when it cannot be started.
ColmapStageReport RunColmapStage(const std::string& stage, const std::vector<std::string>& argv,
                                 const std::string& log_path, int64_t total_hint,
                                 const ProgressCallback& progress);

}  // namespace geoalign
