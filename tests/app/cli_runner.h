#pragma once
// Runs the built geoalign binary as a user would (through the shell, stdout
// and stderr together), for the CLI-level tests of tests/app.
#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <string>

namespace geoalign {

struct CliResult {
  int code;         // exit code, -1 when killed by a signal
  std::string out;  // stdout and stderr together
};

inline CliResult RunCli(const std::string& args) {
  const std::string cmd = std::string(GEOALIGN_BINARY) + " " + args + " 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  std::string out;
  std::array<char, 4096> buf;
  size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), p)) > 0) out.append(buf.data(), n);
  const int status = pclose(p);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, out};
}

}  // namespace geoalign
