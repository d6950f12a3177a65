// libFuzzer target: the nadir.json reader (core/nadir_view) on arbitrary
// bytes: a result or an Error (exit 3), never a crash or undefined behaviour.
// Built and run by scripts/fuzz.sh.
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <string>

#include "core/error.h"
#include "core/nadir_view.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::string path = "/tmp/geoalign_nadir_fuzz_" + std::to_string(getpid()) + ".json";
  FILE* f = std::fopen(path.c_str(), "wb");
  if (f == nullptr) return 0;
  std::fwrite(data, 1, size, f);
  std::fclose(f);
  try {
    geoalign::ReadNadirViewJson(path);
  } catch (const geoalign::Error&) {
  }
  return 0;
}
