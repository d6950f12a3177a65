#pragma once
// Errors in tiers (design.md): bad user input carries an exit code and a
// message naming the file; broken invariants are plain exceptions (exit 1).

#include <stdexcept>
#include <string>

namespace geoalign {

// Exit codes of every subcommand (contract.md).
enum class ExitCode : int {
  kOk = 0,
  kInternal = 1,
  kUsage = 2,
  kBadInput = 3,
  kNoAnswer = 4,
  // Stopped by a signal at a safe point (core/cancel.h): 128 + SIGINT, 128 + SIGTERM.
  kInterrupted = 130,
  kTerminated = 143,
};

// An error that maps to a documented exit code. The message is one line.
class Error : public std::runtime_error {
 public:
  Error(ExitCode code, const std::string& message) : std::runtime_error(message), code_(code) {}
  ExitCode code() const { return code_; }

 private:
  ExitCode code_;
};

// "FILE: PROBLEM", exit 3.
inline Error BadInput(const std::string& file, const std::string& problem) {
  return Error(ExitCode::kBadInput, file + ": " + problem);
}
// Exit 2.
inline Error UsageError(const std::string& message) { return Error(ExitCode::kUsage, message); }
// Exit 4: no trustworthy answer.
inline Error NoAnswer(const std::string& message) { return Error(ExitCode::kNoAnswer, message); }

// The more serious of two exit codes, for batch summaries (not numeric):
// interrupted (130, 143) > internal (1) > bad input (3) > usage (2) >
// no answer (4) > ok (0); a rejection is the least serious failure.
int ExitCodeSeverity(ExitCode code);
ExitCode MoreSevere(ExitCode a, ExitCode b);

}  // namespace geoalign
