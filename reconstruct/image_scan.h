#pragma once
// Which files of a photo folder COLMAP should see: images whose structure is
// intact (a truncated or garbage JPEG is skipped with a reason), with their
// size and EXIF/XMP metadata.

#include <filesystem>
#include <string>
#include <vector>

#include "reconstruct/exif.h"

namespace geoalign {

struct ScannedImage {
  std::string name;  // file name relative to the folder (as COLMAP stores it)
  std::string path;  // full path
  int width = 0;
  int height = 0;
  ImageMetadata metadata;
};

struct SkippedFile {
  std::string name;
  std::string reason;
};

struct ImageScanReport {
  std::vector<ScannedImage> images;  // sorted by name
  std::vector<SkippedFile> skipped;  // non-images, corrupt or unreadable files
};

// Checks one file's container structure without decoding pixels: JPEG
// (markers up to the scan and an end-of-image marker after it), PNG (IHDR and
// IEND), TIFF (exiv2 reads its size). Returns false with a reason.
bool CheckImageFile(const std::filesystem::path& path, int* width, int* height,
                    std::string* reason);

// True for the extensions we pass to COLMAP (.jpg .jpeg .png .tif .tiff, any case).
bool HasImageExtension(const std::filesystem::path& path);

// Scans the top level of `dir` (hidden files ignored). Throws BadInput naming
// the folder when it cannot be listed.
ImageScanReport ScanImageFolder(const std::filesystem::path& dir);

}  // namespace geoalign
