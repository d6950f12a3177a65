#pragma once
// Image files of the renderers (libpng, libjpeg, libtiff behind this header,
// not OpenCV's codecs: docs/architecture.md, "Two executables"): RGBA/RGB/grey
// PNG or JPEG written atomically, and photos read downscaled.

#include <string>

#include "core/image.h"

namespace geoalign {

// 1, 3 (RGB) or 4 (RGBA) channels; the format from the extension. Atomic
// (core/file_util.h). Throws Error(kBadInput) naming the file on failure.
void WriteImageAtomic(const std::string& path, const ImageU8& image, int jpeg_quality = 95);

// An RGB photo, area-downscaled by `scale` (0 < scale <= 1; 1 = as stored).
// Throws Error(kBadInput) naming the file when unreadable, or when its header
// declares more than kMaxDecodePixels (core/image_header.h).
ImageU8 ReadPhotoScaled(const std::string& path, double scale);

}  // namespace geoalign
