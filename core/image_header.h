#pragma once
// The pixel size an image file declares (PNG, JPEG), read from its header
// without decoding, so that a small file declaring an enormous image is
// refused before the decoder allocates for it.

#include <cstdint>
#include <optional>
#include <string>

namespace geoalign {

struct ImageHeaderSize {
  int64_t width = 0;
  int64_t height = 0;
};

// The declared size of a PNG or JPEG; nullopt for another format or a header
// that cannot be read (the decoder then reports the problem).
std::optional<ImageHeaderSize> ReadImageHeaderSize(const std::string& path);

// Decoded images larger than this are refused (about 1 GB as 8-bit RGBA).
constexpr int64_t kMaxDecodePixels = 250'000'000;

// Throws BadInput (exit 3) naming `path` when its header declares more than
// `max_pixels` pixels (or a zero side).
void RequireDecodableSize(const std::string& path, int64_t max_pixels = kMaxDecodePixels);

}  // namespace geoalign
