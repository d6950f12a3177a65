// libFuzzer target: the COLMAP model readers (reconstruct/colmap_model):
// the first byte picks the file (cameras, images, points3D) and the format
// (.bin, .txt); the rest is that file, beside empty but valid other two.
// Every input ends in a model or an Error (exit 3 naming the file), never a
// crash, a hang, an out-of-memory or undefined behaviour. Built and run by
// scripts/fuzz.sh.
#include <unistd.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>

#include "core/error.h"
#include "reconstruct/colmap_model.h"

namespace fs = std::filesystem;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  static const fs::path dir = "/tmp/geoalign_colmap_fuzz_" + std::to_string(getpid());
  const bool binary = (data[0] & 1) != 0;
  const char* names[] = {"cameras", "images", "points3D"};
  const int which = (data[0] >> 1) % 3;
  fs::remove_all(dir);
  fs::create_directories(dir);
  for (int k = 0; k < 3; ++k) {
    std::ofstream out(dir / (std::string(names[k]) + (binary ? ".bin" : ".txt")), std::ios::binary);
    if (k == which) {
      out.write(reinterpret_cast<const char*>(data + 1), static_cast<std::streamsize>(size - 1));
    } else if (binary) {
      out.write(std::string(8, '\0').data(), 8);  // zero entries
    }
  }
  try {
    const geoalign::ColmapModel model =
        binary ? geoalign::ReadColmapModelBinary(dir) : geoalign::ReadColmapModelText(dir);
    (void)model;
  } catch (const geoalign::Error&) {
  }
  return 0;
}
