#pragma once
// The workspace manifest (WS/manifest.json): per stage its status, the
// fingerprint of its inputs and options, its timings and figures. A rerun
// skips a stage whose fingerprint is unchanged and whose outputs exist, and
// resumes after an interruption (a stage left "running" is redone).

#include <filesystem>
#include <string>
#include <vector>

#include "core/json_io.h"

namespace geoalign {

// 64-bit FNV-1a as 16 hex digits; stable across runs and machines.
std::string FingerprintOf(const std::string& text);
// Fingerprint of files by name, size and modification time (not content:
// photos are large), in sorted order. A missing file fingerprints as such.
std::string FingerprintOfFiles(const std::vector<std::filesystem::path>& files);

struct StageRecord {
  std::string status;       // "running", "done", "failed"
  std::string fingerprint;  // inputs + options
  double time_s = 0;
  std::string reason;  // when failed
  Json options;        // effective options
  Json figures;        // the stage's numbers, for the report
};

class Manifest {
 public:
  // Loads WS/manifest.json if present (a corrupt one is discarded with a
  // warning: it only costs a recomputation).
  explicit Manifest(const std::filesystem::path& workspace);

  // True when the stage is done with this fingerprint and every output exists.
  bool IsUpToDate(const std::string& stage, const std::string& fingerprint,
                  const std::vector<std::filesystem::path>& outputs) const;
  const StageRecord* Find(const std::string& stage) const;

  void MarkRunning(const std::string& stage, const std::string& fingerprint, const Json& options);
  void MarkDone(const std::string& stage, double time_s, const Json& figures);
  void MarkFailed(const std::string& stage, double time_s, const std::string& reason);
  // Forgets every stage (for --force).
  void Clear();
  // Forgets one stage (its outputs were removed: it is no longer done).
  void Forget(const std::string& stage);

  Json ToJson() const;
  const std::filesystem::path& path() const { return path_; }

 private:
  void Save() const;  // atomic
  std::filesystem::path path_;
  std::vector<std::pair<std::string, StageRecord>> stages_;  // in pipeline order
  StageRecord& Get(const std::string& stage);
};

}  // namespace geoalign
