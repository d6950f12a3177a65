#pragma once
// Runs the built geoalign binary as a user would (through the shell, stdout
// and stderr together), for the CLI-level tests of tests/app.
#include <string>

#include "tests/shell_run.h"

namespace geoalign {

using CliResult = testing::ShellResult;

inline CliResult RunCli(const std::string& args) {
  return testing::RunShell(std::string(GEOALIGN_BINARY) + " " + args);
}

}  // namespace geoalign
