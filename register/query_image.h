#pragma once
// Query loading with its alpha mask, in core's ImageU8 (no OpenCV type).

#include <cstddef>  // core/image.h uses size_t
#include <string>

#include "core/image.h"

namespace geoalign {

struct QueryImage {
  ImageU8 image;  // RGB
  ImageU8 mask;   // 255 valid; empty = all valid
};

// Reads a photo or a render (PNG alpha = validity mask, 16-bit scaled to 8).
// Throws BadInput (exit 3) naming the file when unreadable, or when its header
// declares more pixels than core/image_header.h's decode budget (checked
// before the decoder allocates them).
QueryImage LoadQueryImage(const std::string& path);

}  // namespace geoalign
