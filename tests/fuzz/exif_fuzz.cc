// libFuzzer target: the photo metadata reader (reconstruct/exif: EXIF, GPS,
// XMP through exiv2) on arbitrary bytes named as a JPEG: it never throws for
// a bad file (nullopt with a reason, or what it could read), never crashes.
// Built and run by scripts/fuzz.sh.
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <string>

#include "reconstruct/exif.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::string path = "/tmp/geoalign_exif_fuzz_" + std::to_string(getpid()) + ".jpg";
  FILE* f = std::fopen(path.c_str(), "wb");
  if (f == nullptr) return 0;
  std::fwrite(data, 1, size, f);
  std::fclose(f);
  std::string error;
  const auto metadata = geoalign::ReadImageMetadata(path, &error);
  if (metadata) (void)metadata->FocalLengthPixels();
  return 0;
}
