#include "core/image_header.h"

#include <array>
#include <fstream>
#include <vector>

#include "core/error.h"

namespace geoalign {

namespace {

uint32_t BigEndian32(const unsigned char* p) {
  return (uint32_t{p[0]} << 24) | (uint32_t{p[1]} << 16) | (uint32_t{p[2]} << 8) | uint32_t{p[3]};
}
uint32_t BigEndian16(const unsigned char* p) { return (uint32_t{p[0]} << 8) | uint32_t{p[1]}; }

std::optional<ImageHeaderSize> PngSize(std::ifstream& in) {
  // Signature (8), IHDR length (4), "IHDR" (4), width (4), height (4).
  std::array<unsigned char, 24> h{};
  in.seekg(0);
  if (!in.read(reinterpret_cast<char*>(h.data()), h.size())) return std::nullopt;
  if (h[12] != 'I' || h[13] != 'H' || h[14] != 'D' || h[15] != 'R') return std::nullopt;
  return ImageHeaderSize{BigEndian32(&h[16]), BigEndian32(&h[20])};
}

std::optional<ImageHeaderSize> JpegSize(std::ifstream& in) {
  in.seekg(2);
  for (int segments = 0; segments < 10000; ++segments) {
    unsigned char m[4];
    if (!in.read(reinterpret_cast<char*>(m), 2)) return std::nullopt;
    if (m[0] != 0xFF) return std::nullopt;
    while (m[1] == 0xFF) {  // fill bytes
      if (!in.read(reinterpret_cast<char*>(&m[1]), 1)) return std::nullopt;
    }
    const unsigned marker = m[1];
    if (marker == 0xD8 || (marker >= 0xD0 && marker <= 0xD7) || marker == 0x01) continue;
    if (marker == 0xD9 || marker == 0xDA) return std::nullopt;  // no frame header before data
    if (!in.read(reinterpret_cast<char*>(m), 2)) return std::nullopt;
    const uint32_t length = BigEndian16(m);
    if (length < 2) return std::nullopt;
    const bool frame =
        marker >= 0xC0 && marker <= 0xCF && marker != 0xC4 && marker != 0xC8 && marker != 0xCC;
    if (frame) {
      unsigned char f[5];
      if (!in.read(reinterpret_cast<char*>(f), 5)) return std::nullopt;
      return ImageHeaderSize{BigEndian16(&f[3]), BigEndian16(&f[1])};
    }
    in.seekg(length - 2, std::ios::cur);
  }
  return std::nullopt;
}

}  // namespace

std::optional<ImageHeaderSize> ReadImageHeaderSize(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return std::nullopt;
  std::array<unsigned char, 8> magic{};
  if (!in.read(reinterpret_cast<char*>(magic.data()), magic.size())) return std::nullopt;
  static constexpr std::array<unsigned char, 8> kPng = {0x89, 'P',  'N',  'G',
                                                        0x0D, 0x0A, 0x1A, 0x0A};
  if (magic == kPng) return PngSize(in);
  if (magic[0] == 0xFF && magic[1] == 0xD8) return JpegSize(in);
  return std::nullopt;
}

void RequireDecodableSize(const std::string& path, int64_t max_pixels) {
  const std::optional<ImageHeaderSize> size = ReadImageHeaderSize(path);
  if (!size) return;
  if (size->width <= 0 || size->height <= 0) {
    throw BadInput(path, "the image header declares a " + std::to_string(size->width) + " x " +
                             std::to_string(size->height) + " image");
  }
  const double pixels = static_cast<double>(size->width) * static_cast<double>(size->height);
  if (pixels > static_cast<double>(max_pixels)) {
    throw BadInput(path, "the image declares " + std::to_string(size->width) + " x " +
                             std::to_string(size->height) + " pixels, more than the " +
                             std::to_string(max_pixels / 1'000'000) +
                             " megapixels geoalign decodes (decoding would take about " +
                             std::to_string(static_cast<int64_t>(pixels * 4 / 1e9)) + " GB)");
  }
}

}  // namespace geoalign
