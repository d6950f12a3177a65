// libFuzzer target: core/ply_io's readers on arbitrary bytes. Every input must
// end in a result or an Error (exit 3 naming the file), never a crash, an
// out-of-memory, a hang or undefined behaviour. Built and run by scripts/fuzz.sh.
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <string>

#include "core/error.h"
#include "core/ply_io.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::string path = "/tmp/geoalign_ply_fuzz_" + std::to_string(getpid()) + ".ply";
  FILE* f = std::fopen(path.c_str(), "wb");
  if (f == nullptr) return 0;
  std::fwrite(data, 1, size, f);
  std::fclose(f);
  using geoalign::Error;
  try {
    geoalign::ReadPointsPly(path);
  } catch (const Error&) {
  }
  try {
    geoalign::ReadSplatsPly(path);
  } catch (const Error&) {
  }
  try {
    geoalign::ReadMeshPly(path);
  } catch (const Error&) {
  }
  return 0;
}
