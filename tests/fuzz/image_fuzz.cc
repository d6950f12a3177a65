// libFuzzer target: the images geoalign hands to OpenCV's decoders, through
// the functions it reads them with: core/image_header's check of the declared
// size (RequireDecodableSize), then the photos of the true orthophoto render
// (render/image_io's ReadPhotoScaled) and the queries of register and locate
// (register/query_image's LoadQueryImage). Every input must end in an image or
// an Error with exit 3 (naming the file); anything else escaping, a crash, an
// out-of-memory, a hang or undefined behaviour is a finding. Built and run by
// scripts/fuzz.sh.
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "core/error.h"
#include "core/image_header.h"
#include "register/query_image.h"
#include "render/image_io.h"

namespace {

// Images declared within geoalign's decode budget (250 megapixels) are
// legitimate: decoding one from a few bytes only takes the fuzzer's memory and
// time, so the fuzzer refuses them above this first (the same check, with a
// smaller budget); the functions below then check again with the real one.
constexpr int64_t kFuzzMaxPixels = 4'000'000;

template <typename F>
void ExpectImageOrBadInput(F&& read) {
  try {
    read();
  } catch (const geoalign::Error& e) {
    if (e.code() != geoalign::ExitCode::kBadInput) {
      std::fprintf(stderr, "image_fuzz: an Error that is not bad input: %s\n", e.what());
      std::abort();
    }
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::string path = "/tmp/geoalign_image_fuzz_" + std::to_string(getpid()) + ".jpg";
  FILE* f = std::fopen(path.c_str(), "wb");
  if (f == nullptr) return 0;
  std::fwrite(data, 1, size, f);
  std::fclose(f);
  try {
    geoalign::RequireDecodableSize(path, kFuzzMaxPixels);
  } catch (const geoalign::Error& e) {
    if (e.code() != geoalign::ExitCode::kBadInput) std::abort();
    return 0;
  }
  ExpectImageOrBadInput([&] { geoalign::ReadPhotoScaled(path, 0.5); });
  ExpectImageOrBadInput([&] { geoalign::LoadQueryImage(path); });
  return 0;
}
