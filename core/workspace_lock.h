#pragma once
// One writer per workspace: an advisory lock (flock) on WS/.geoalign.lock,
// which names its holder ("pid PID host HOST command CMD since UTC"). The lock
// goes with the holder's process: a lock file left by a process that died
// (killed, power cut) is not held, and the next writer takes it over and says
// so in `took_over()`. On NFS, flock is NFS byte-range locking (Linux >= 2.6.12).

#include <filesystem>
#include <string>

namespace geoalign {

class WorkspaceLock {
 public:
  // Takes the lock of `workspace` (which must exist) for `command` (e.g. "run").
  // Throws BadInput (exit 3) naming the holder when another process has it.
  WorkspaceLock(const std::filesystem::path& workspace, const std::string& command);
  ~WorkspaceLock();
  WorkspaceLock(const WorkspaceLock&) = delete;
  WorkspaceLock& operator=(const WorkspaceLock&) = delete;

  // Non-empty when a stale lock (its process gone) was taken over: what it said.
  const std::string& took_over() const { return took_over_; }
  static std::filesystem::path LockPath(const std::filesystem::path& workspace);

 private:
  std::filesystem::path path_;
  int fd_ = -1;
  std::string took_over_;
};

}  // namespace geoalign
