#pragma once
// Child processes with an argument vector (no shell): output captured line by
// line into a log file and a callback, interruption forwarded to the child.

#include <functional>
#include <string>
#include <vector>

#include "core/cancel.h"

namespace geoalign {

struct SubprocessOptions {
  std::vector<std::string> argv;  // argv[0] is looked up on PATH
  std::string log_path;           // stdout+stderr appended here when non-empty
  // Called for every line of output (stdout and stderr interleaved), without
  // the newline, from the calling thread.
  std::function<void(const std::string& line)> on_line;
  bool capture_stdout = true;  // false: the child's stdout goes to /dev/null
  int tail_lines = 20;         // how many last lines the result keeps
  // A program to run (argv[0] not empty) and tail_lines >= 0.
  bool IsValid(std::string* error) const;
};

struct SubprocessResult {
  bool started = false;           // false when the program could not be run
  int exit_code = -1;             // valid when the child exited normally
  int term_signal = 0;            // non-zero when the child was killed by a signal
  bool interrupted = false;       // we forwarded an interruption to it
  std::string error;              // why it could not be started
  std::vector<std::string> tail;  // the last lines of output
  bool Succeeded() const { return started && term_signal == 0 && exit_code == 0; }
  std::string TailText() const;  // tail joined with " | "
};

// Runs to completion. Never throws for a failing child; throws Error(kBadInput)
// only when the log file cannot be opened.
SubprocessResult RunSubprocess(const SubprocessOptions& options);

// Interruption (core/cancel.h): RunSubprocess forwards the flag that
// SIGINT/SIGTERM set to its children as SIGTERM (then SIGKILL after 5 s).

// Absolute path of the running executable (/proc/self/exe).
std::string CurrentExecutablePath();

}  // namespace geoalign
