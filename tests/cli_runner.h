#pragma once
// Runs the built geoalign binary as a user would (through the shell, stdout
// and stderr together), for the CLI-level tests of tests/app; and runs it
// with a signal sent mid-run (the interruption tests of tests/app and
// tests/pipeline).
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <string>
#include <thread>
#include <vector>

#include "tests/shell_run.h"

namespace geoalign {

using CliResult = testing::ShellResult;

inline CliResult RunCli(const std::string& args) {
  return testing::RunShell(std::string(GEOALIGN_BINARY) + " " + args);
}

struct SignalledRun {
  int status = -1;            // the wait status
  bool sent = false;          // false: the needle never came or the process had ended
  double after_signal_s = 0;  // from the signal to the end of the process's stderr
};

// Runs `geoalign ARGS` (stderr read line by line); on the first stderr line
// that contains any of `needles`, waits `delay_s` and sends `signal` if the
// process still runs; then waits for its end.
inline SignalledRun RunAndSignal(const std::string& args, const std::vector<std::string>& needles,
                                 int signal, double delay_s = 0.0) {
  using Clock = std::chrono::steady_clock;
  const std::string cmd = std::string(GEOALIGN_BINARY) + " " + args;
  SignalledRun out;
  int fds[2];
  if (pipe(fds) != 0) return out;
  const pid_t pid = fork();
  if (pid == 0) {
    dup2(fds[1], 2);
    close(fds[0]);
    execl("/bin/sh", "sh", "-c", ("exec " + cmd).c_str(), nullptr);
    _exit(127);
  }
  close(fds[1]);
  FILE* err = fdopen(fds[0], "r");
  char line[4096];
  bool seen = false, reaped = false;
  while (!seen && fgets(line, sizeof(line), err)) {
    for (const auto& n : needles) seen |= std::string(line).find(n) != std::string::npos;
  }
  int status = 0;
  if (seen) {
    if (delay_s > 0) std::this_thread::sleep_for(std::chrono::duration<double>(delay_s));
    reaped = waitpid(pid, &status, WNOHANG) == pid;
    if (!reaped) {
      kill(pid, signal);
      out.sent = true;
    }
  }
  const auto t0 = Clock::now();
  while (fgets(line, sizeof(line), err)) {
  }
  fclose(err);
  if (!reaped) waitpid(pid, &status, 0);
  out.after_signal_s = std::chrono::duration<double>(Clock::now() - t0).count();
  out.status = status;
  return out;
}

}  // namespace geoalign
