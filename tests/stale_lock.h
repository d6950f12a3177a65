#pragma once
// A workspace lock left by a process that died holding it (a SIGKILLed run),
// for the lock tests of tests/core and tests/pipeline.
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <string>

#include "core/workspace_lock.h"

namespace geoalign::testing {

// Forks a process that takes `ws`'s lock as `command` and dies by SIGKILL
// holding it. Returns its pid, or -1 when it could not be started or did not
// die that way (the lock file then may not be there).
inline pid_t LeaveStaleLock(const std::filesystem::path& ws, const std::string& command) {
  const pid_t child = fork();
  if (child < 0) return -1;
  if (child == 0) {
    const WorkspaceLock lock(ws, command);
    kill(getpid(), SIGKILL);
    _exit(0);
  }
  int status = 0;
  waitpid(child, &status, 0);
  return WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL ? child : -1;
}

}  // namespace geoalign::testing
