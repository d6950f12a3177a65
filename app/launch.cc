// The `geoalign` executable. `geoalign render` runs here, in a process that
// loads only what the renderer needs (Embree, libpng, libjpeg, libtiff,
// OpenCV's core and imgproc: some 33 shared libraries, 16 ms of CPU to start);
// every other subcommand is handed over (execv, same process, arguments and
// environment) to the whole program, libexec/geoalign/geoalign-full beside it,
// which links GDAL, PCL, Ceres, exiv2 and OpenCV's codecs (some 170 libraries,
// 0.15 s of CPU to load and relocate before main). See docs/architecture.md.
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <string>

#include "app/commands.h"
#include "core/huge_pages.h"
#include "core/subprocess.h"

namespace {

namespace fs = std::filesystem;

// The build tree keeps it in build/libexec/geoalign/, an install in
// <prefix>/libexec/geoalign/ beside <prefix>/bin/.
std::string FullProgram(std::string* looked) {
  const fs::path dir = fs::path(geoalign::CurrentExecutablePath()).parent_path();
  for (const fs::path& p : {dir / "libexec" / "geoalign" / "geoalign-full",
                            dir.parent_path() / "libexec" / "geoalign" / "geoalign-full"}) {
    if (::access(p.c_str(), X_OK) == 0) return p.string();
    *looked += (looked->empty() ? "" : ", ") + p.string();
  }
  return "";
}

}  // namespace

int main(int argc, char** argv) {
  // malloc's tunables (core/huge_pages.h) take effect when a program starts:
  // set for the program exec'd; `render` execs itself once to have them.
  if (argc >= 2 && std::strcmp(argv[1], "render") == 0) {
    geoalign::RestartWithMallocTunables(argv);
    return geoalign::RunGuarded(&geoalign::RunRender, argc - 1, argv + 1);
  }
  std::string looked;
  const std::string full = FullProgram(&looked);
  if (!full.empty()) geoalign::ExecWithMallocTunables(full.c_str(), argv);
  std::fprintf(stderr, "error: internal: cannot run geoalign-full (%s): %s\n", looked.c_str(),
               full.empty() ? "not found" : std::strerror(errno));
  return 1;
}
