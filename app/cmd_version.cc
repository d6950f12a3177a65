#include <cstdio>

#include "app/cli.h"
#include "app/commands.h"

#ifndef GEOALIGN_VERSION
#define GEOALIGN_VERSION "unknown"
#endif

namespace geoalign {

int RunVersion(int argc, char** argv) {
  CLI::App app("Print the version", "version");
  if (auto code = ParseCommandLine(&app, argc, argv)) return *code;
  std::printf("geoalign %s\n", GEOALIGN_VERSION);
  return 0;
}

}  // namespace geoalign
