#pragma once
// Shared CLI plumbing: common flags, parsing with the documented exit codes,
// and the progress/log set-up of a subcommand.

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "core/progress.h"

namespace geoalign {

struct CommonFlags {
  bool json_progress = false;  // JSON lines on stderr
  bool quiet = false;          // no progress bar, warnings only
  bool verbose = false;        // debug log
  int threads = 0;             // 0 = all cores
};

// Adds --json-progress, --quiet, --verbose, --threads.
void AddCommonFlags(CLI::App* app, CommonFlags* flags);

// Adds --index-cache DIR (default: *dir as given) and --no-index-cache: where
// the prepared satellite (register/satellite_index.h) is kept across runs.
void AddIndexCacheFlags(CLI::App* app, std::string* dir, bool* off);

// Parses; on --help prints it and returns 0, on a usage error prints
// `error: ...` and returns 2; returns nullopt when the command should run.
std::optional<int> ParseCommandLine(CLI::App* app, int argc, char** argv);

// Installs the log sink for the flags and returns the progress reporter
// (terminal bar on a tty, JSON lines with --json-progress, else none).
class CliSession {
 public:
  explicit CliSession(const CommonFlags& flags);
  ~CliSession();
  const ProgressCallback& progress() const { return progress_; }

 private:
  std::unique_ptr<ProgressSink> sink_;
  ProgressCallback progress_;
};

// Input checks of RunX functions: throw BadInput (exit 3) naming the path.
void RequireReadableFile(const std::string& path, const std::string& flag);
void RequireDirectory(const std::string& path, const std::string& flag);
// An output path (`flag`): not one of `inputs` (UsageError, exit 2: it would
// be overwritten), and with a folder to go in (BadInput, exit 3, when a
// parent is a file).
void RequireOutputPath(const std::string& path, const std::string& flag,
                       const std::vector<std::string>& inputs);

// Throws the "not implemented yet" internal error (exit 1).
[[noreturn]] void NotImplementedYet(const std::string& what);

}  // namespace geoalign
