#include "reconstruct/image_scan.h"

#include <algorithm>
#include <cctype>
#include <cstring>
#include <fstream>

#include "core/error.h"

namespace geoalign {
namespace fs = std::filesystem;

namespace {

std::string Lower(std::string s) {
  for (auto& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

bool ReadAll(const fs::path& path, std::string* bytes) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return false;
  in.seekg(0, std::ios::end);
  const std::streamoff size = in.tellg();
  if (size < 0) return false;
  bytes->resize(static_cast<size_t>(size));
  in.seekg(0);
  in.read(bytes->data(), size);
  return static_cast<bool>(in);
}

int U16(const std::string& b, size_t i) {
  return (static_cast<unsigned char>(b[i]) << 8) | static_cast<unsigned char>(b[i + 1]);
}
uint32_t U32(const std::string& b, size_t i) {
  return (static_cast<uint32_t>(U16(b, i)) << 16) | static_cast<uint32_t>(U16(b, i + 2));
}

bool CheckJpeg(const std::string& b, int* width, int* height, std::string* reason) {
  size_t i = 2;
  bool have_sof = false;
  while (true) {
    if (i + 4 > b.size()) return *reason = "truncated JPEG (no image data)", false;
    if (static_cast<unsigned char>(b[i]) != 0xFF) {
      return *reason = "corrupt JPEG (bad marker at byte " + std::to_string(i) + ")", false;
    }
    const int marker = static_cast<unsigned char>(b[i + 1]);
    if (marker == 0xFF) {  // fill byte
      ++i;
      continue;
    }
    if (marker == 0xD8 || (marker >= 0xD0 && marker <= 0xD7) || marker == 0x01) {
      i += 2;
      continue;
    }
    if (marker == 0xD9) return *reason = "corrupt JPEG (ends before its image data)", false;
    const int length = U16(b, i + 2);
    if (length < 2 || i + 2 + length > b.size()) {
      return *reason = "truncated JPEG (segment runs past the end of the file)", false;
    }
    const bool sof =
        marker >= 0xC0 && marker <= 0xCF && marker != 0xC4 && marker != 0xC8 && marker != 0xCC;
    if (sof) {
      if (length < 8) return *reason = "corrupt JPEG (short frame header)", false;
      *height = U16(b, i + 5);
      *width = U16(b, i + 7);
      have_sof = true;
    }
    if (marker == 0xDA) {  // start of scan: the entropy-coded data follows
      if (!have_sof || *width <= 0 || *height <= 0) {
        return *reason = "corrupt JPEG (no frame size before the image data)", false;
      }
      // Entropy-coded data cannot hold FF D9 (FF is stuffed), so an
      // end-of-image marker after the scan start means the data is complete.
      const size_t scan = i + 2 + length;
      for (size_t k = b.size() - 1; k > scan; --k) {
        if (static_cast<unsigned char>(b[k]) == 0xD9 &&
            static_cast<unsigned char>(b[k - 1]) == 0xFF) {
          return true;
        }
      }
      return *reason = "truncated JPEG (no end-of-image marker)", false;
    }
    i += 2 + length;
  }
}

bool CheckPng(const std::string& b, int* width, int* height, std::string* reason) {
  if (b.size() < 33 || b.compare(12, 4, "IHDR") != 0) {
    return *reason = "corrupt PNG (no IHDR)", false;
  }
  *width = static_cast<int>(U32(b, 16));
  *height = static_cast<int>(U32(b, 20));
  if (*width <= 0 || *height <= 0) return *reason = "corrupt PNG (zero size)", false;
  if (b.size() < 45 || b.find("IEND", b.size() - 12) == std::string::npos) {
    return *reason = "truncated PNG (no IEND)", false;
  }
  return true;
}

}  // namespace

bool HasImageExtension(const fs::path& path) {
  const std::string ext = Lower(path.extension().string());
  return ext == ".jpg" || ext == ".jpeg" || ext == ".png" || ext == ".tif" || ext == ".tiff";
}

bool CheckImageFile(const fs::path& path, int* width, int* height, std::string* reason) {
  *width = *height = 0;
  std::string b;
  if (!ReadAll(path, &b)) return *reason = "unreadable", false;
  if (b.empty()) return *reason = "empty file", false;
  if (b.size() >= 3 && static_cast<unsigned char>(b[0]) == 0xFF &&
      static_cast<unsigned char>(b[1]) == 0xD8 && static_cast<unsigned char>(b[2]) == 0xFF) {
    return CheckJpeg(b, width, height, reason);
  }
  if (b.size() >= 8 && std::memcmp(b.data(), "\x89PNG\r\n\x1a\n", 8) == 0) {
    return CheckPng(b, width, height, reason);
  }
  if (b.size() >= 4 &&
      (std::memcmp(b.data(), "II*\0", 4) == 0 || std::memcmp(b.data(), "MM\0*", 4) == 0)) {
    std::string error;
    auto meta = ReadImageMetadata(path, &error);
    if (!meta || meta->width <= 0 || meta->height <= 0) {
      return *reason = "corrupt TIFF (" + (error.empty() ? "no size" : error) + ")", false;
    }
    *width = meta->width;
    *height = meta->height;
    return true;
  }
  return *reason = "not a JPEG, PNG or TIFF image (despite its extension)", false;
}

ImageScanReport ScanImageFolder(const fs::path& dir) {
  ImageScanReport report;
  std::error_code ec;
  fs::directory_iterator it(dir, ec);
  if (ec) throw BadInput(dir.string(), "cannot list the folder: " + ec.message());
  std::vector<fs::path> files;
  for (; it != fs::directory_iterator(); it.increment(ec)) {
    if (ec) throw BadInput(dir.string(), "cannot list the folder: " + ec.message());
    const std::string name = it->path().filename().string();
    if (name.empty() || name[0] == '.') continue;
    if (it->is_directory(ec)) continue;
    files.push_back(it->path());
  }
  std::sort(files.begin(), files.end());
  for (const auto& path : files) {
    const std::string name = path.filename().string();
    if (!HasImageExtension(path)) {
      report.skipped.push_back({name, "not an image (extension)"});
      continue;
    }
    ScannedImage image;
    std::string reason;
    if (!CheckImageFile(path, &image.width, &image.height, &reason)) {
      report.skipped.push_back({name, reason});
      continue;
    }
    image.name = name;
    image.path = path.string();
    std::string error;
    if (auto meta = ReadImageMetadata(path, &error)) image.metadata = *meta;
    image.metadata.path = image.path;
    image.metadata.width = image.width;  // the frame header is the truth
    image.metadata.height = image.height;
    report.images.push_back(std::move(image));
  }
  return report;
}

}  // namespace geoalign
