#pragma once
// The pixel size an image file declares (PNG, JPEG, TIFF), read from its
// header without decoding, so that a small file declaring an enormous image
// is refused before the decoder allocates for it.

#include <cstdint>
#include <optional>
#include <string>

namespace geoalign {

enum class ImageFormat { kOther, kPng, kJpeg, kTiff };

// "PNG", "JPEG", "TIFF" (or "image" for kOther), for messages.
const char* ImageFormatName(ImageFormat format);

struct ImageHeaderSize {
  int64_t width = 0;
  int64_t height = 0;
  // The largest block the decoder reads at once, when the header declares one
  // (a TIFF's tiles, or its strips: width x rows per strip); 0 = none.
  int64_t block_width = 0;
  int64_t block_height = 0;
};

// The declared size of a PNG, JPEG or TIFF (the first page); nullopt for
// another format or a header that cannot be read.
std::optional<ImageHeaderSize> ReadImageHeaderSize(const std::string& path);

// Decoded images larger than this are refused (about 1 GB as 8-bit RGBA).
constexpr int64_t kMaxDecodePixels = 250'000'000;

// What may be handed to the decoder (the decoders are picked from the bytes,
// not the name). Throws BadInput (exit 3) naming `path` when the
// file is not a PNG, JPEG or TIFF (the formats geoalign reads photos and
// queries in; OpenCV's other decoders are never reached), when such a file's
// header cannot be read (truncated or corrupt before its size), or when it
// declares more than `max_pixels` pixels, a zero side, or TIFF tiles larger
// than twice the image (or 2048 x 2048 for a small one) or `max_pixels`. A missing or empty file is
// left to the decoder, which reports it.
// Returns the format (nullopt for a missing or empty file).
std::optional<ImageFormat> RequireDecodableSize(const std::string& path,
                                                int64_t max_pixels = kMaxDecodePixels);

}  // namespace geoalign
