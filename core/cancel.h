#pragma once
// Cooperative cancellation. InstallInterruptHandlers() (the CLI, once) makes
// SIGINT/SIGTERM set a flag instead of killing the process; library code only
// reads that flag at safe points (between stages, between the items of a long
// loop) and throws Interrupted, which unwinds to the caller without leaving a
// half-written output (every output is written to a temporary name first).
// Child processes get the signal forwarded by RunSubprocess (core/subprocess.h).

#include <stdexcept>
#include <string>

namespace geoalign {

void InstallInterruptHandlers();
bool InterruptRequested();
// The signal that was received (SIGINT, SIGTERM), 0 when none.
int InterruptSignal();
// The exit code of a process stopped by that signal: 128 + signal (130, 143).
int InterruptExitCode();
void ClearInterruptForTesting();
// Sets the flag as the handler would (tests).
void RequestInterruptForTesting(int signal);

// Thrown at a safe point after an interruption; `where` names the point.
class Interrupted : public std::runtime_error {
 public:
  explicit Interrupted(const std::string& where);
  int signal() const { return signal_; }

 private:
  int signal_;
};

// Throws Interrupted when an interruption was requested.
void ThrowIfInterrupted(const std::string& where);

}  // namespace geoalign
