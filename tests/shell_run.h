#pragma once
// Runs a command line through the shell, stdout and stderr together: for the
// tests and benchmarks that drive the geoalign binary, colmap or GDAL's tools
// as a user would (library code uses core/subprocess, with an argv and no shell).
#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <string>

namespace geoalign::testing {

struct ShellResult {
  int code;         // exit code, -1 when killed by a signal
  std::string out;  // stdout and stderr together
};

inline ShellResult RunShell(const std::string& cmd) {
  FILE* p = popen((cmd + " 2>&1").c_str(), "r");
  if (p == nullptr) return {-1, "popen failed: " + cmd};
  std::string out;
  std::array<char, 4096> buf;
  size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), p)) > 0) out.append(buf.data(), n);
  const int status = pclose(p);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, out};
}

}  // namespace geoalign::testing
