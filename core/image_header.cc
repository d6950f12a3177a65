#include "core/image_header.h"

#include <algorithm>
#include <array>
#include <fstream>

#include "core/error.h"

namespace geoalign {

namespace {

// A TIFF tile larger than its image is legitimate (256 x 256 tiles on a 100 x
// 100 image) up to this.
constexpr double kMaxBlockPixels = 4'194'304;  // 2048 x 2048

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
  ImageHeaderSize s;
  s.width = BigEndian32(&h[16]);
  s.height = BigEndian32(&h[20]);
  return s;
}

// The frame header's size, scanning the markers as libjpeg does (bytes that
// are not a marker are skipped, as libjpeg skips them with a warning).
std::optional<ImageHeaderSize> JpegSize(std::ifstream& in) {
  in.seekg(2);
  for (int segments = 0; segments < 100000; ++segments) {
    unsigned char m[4];
    do {  // to the next 0xFF
      if (!in.read(reinterpret_cast<char*>(m), 1)) return std::nullopt;
    } while (m[0] != 0xFF);
    do {  // fill bytes
      if (!in.read(reinterpret_cast<char*>(&m[1]), 1)) return std::nullopt;
    } while (m[1] == 0xFF);
    const unsigned marker = m[1];
    if (marker == 0x00 || marker == 0xD8 || (marker >= 0xD0 && marker <= 0xD7) || marker == 0x01) {
      continue;
    }
    if (marker == 0xD9 || marker == 0xDA) return std::nullopt;  // no frame header before data
    if (!in.read(reinterpret_cast<char*>(m), 2)) return std::nullopt;
    const uint32_t length = BigEndian16(m);
    if (length < 2) return std::nullopt;
    const bool frame =
        marker >= 0xC0 && marker <= 0xCF && marker != 0xC4 && marker != 0xC8 && marker != 0xCC;
    if (frame) {
      unsigned char f[5];
      if (!in.read(reinterpret_cast<char*>(f), 5)) return std::nullopt;
      ImageHeaderSize s;
      s.width = BigEndian16(&f[3]);
      s.height = BigEndian16(&f[1]);
      return s;
    }
    in.seekg(length - 2, std::ios::cur);
  }
  return std::nullopt;
}

// TIFF (classic and BigTIFF), in the file's byte order.
class TiffReader {
 public:
  TiffReader(std::ifstream& in, bool little) : in_(in), little_(little) {}
  std::optional<uint64_t> Unsigned(int bytes) {
    std::array<unsigned char, 8> b{};
    if (!in_.read(reinterpret_cast<char*>(b.data()), bytes)) return std::nullopt;
    return Decode(b.data(), bytes);
  }
  uint64_t Decode(const unsigned char* b, int bytes) const {
    uint64_t v = 0;
    for (int i = 0; i < bytes; ++i) {
      const uint64_t byte = little_ ? b[i] : b[bytes - 1 - i];
      v |= byte << (8 * i);
    }
    return v;
  }

 private:
  std::ifstream& in_;
  bool little_;
};

// An IFD entry's single integer value as libtiff takes it (BYTE, SHORT, LONG,
// LONG8 and their signed kinds); nullopt for another type, a count other than
// 1, or a negative value (libtiff refuses those).
std::optional<int64_t> TiffEntryValue(const TiffReader& r, uint32_t type, uint64_t count,
                                      const unsigned char* value, bool big_tiff) {
  if (count != 1) return std::nullopt;
  int bytes = 0;
  bool is_signed = false;
  switch (type) {
    case 1:
      bytes = 1;
      break;
    case 6:
      bytes = 1;
      is_signed = true;
      break;
    case 3:
      bytes = 2;
      break;
    case 8:
      bytes = 2;
      is_signed = true;
      break;
    case 4:
      bytes = 4;
      break;
    case 9:
      bytes = 4;
      is_signed = true;
      break;
    case 16:
      bytes = 8;
      break;
    case 17:
      bytes = 8;
      is_signed = true;
      break;
    default:
      return std::nullopt;
  }
  if (bytes == 8 && !big_tiff) return std::nullopt;  // not inline in a classic TIFF
  const uint64_t v = r.Decode(value, bytes);
  if (is_signed && (v >> (8 * bytes - 1)) != 0) return std::nullopt;
  if (v > static_cast<uint64_t>(INT64_MAX)) return std::nullopt;
  return static_cast<int64_t>(v);
}

std::optional<ImageHeaderSize> TiffSize(std::ifstream& in, bool little, bool big_tiff) {
  TiffReader r(in, little);
  in.seekg(big_tiff ? 8 : 4);
  const std::optional<uint64_t> ifd = r.Unsigned(big_tiff ? 8 : 4);
  if (!ifd || *ifd > static_cast<uint64_t>(INT64_MAX)) return std::nullopt;
  in.seekg(static_cast<std::streamoff>(*ifd));
  const std::optional<uint64_t> entries = r.Unsigned(big_tiff ? 8 : 2);
  if (!entries || *entries > 65535) return std::nullopt;  // libtiff's bound
  int64_t width = -1, height = -1, rows_per_strip = -1, tile_width = -1, tile_height = -1;
  for (uint64_t i = 0; i < *entries; ++i) {
    std::array<unsigned char, 20> e{};
    if (!in.read(reinterpret_cast<char*>(e.data()), big_tiff ? 20 : 12)) break;
    const uint64_t tag = r.Decode(&e[0], 2);
    int64_t* field = nullptr;
    if (tag == 256) field = &width;
    if (tag == 257) field = &height;
    if (tag == 278) field = &rows_per_strip;
    if (tag == 322) field = &tile_width;
    if (tag == 323) field = &tile_height;
    if (field == nullptr || *field >= 0) continue;  // the first of duplicates counts
    const uint64_t count = big_tiff ? r.Decode(&e[4], 8) : r.Decode(&e[4], 4);
    const std::optional<int64_t> v = TiffEntryValue(r, static_cast<uint32_t>(r.Decode(&e[2], 2)),
                                                    count, big_tiff ? &e[12] : &e[8], big_tiff);
    if (!v) return std::nullopt;
    *field = *v;
  }
  if (width < 0 || height < 0) return std::nullopt;
  ImageHeaderSize s;
  s.width = width;
  s.height = height;
  if (tile_width >= 0 || tile_height >= 0) {
    s.block_width = std::max<int64_t>(tile_width, 0);
    s.block_height = std::max<int64_t>(tile_height, 0);
  } else {
    s.block_width = width;
    s.block_height = rows_per_strip > 0 ? std::min(rows_per_strip, height) : height;
  }
  return s;
}

ImageFormat FormatOf(const std::array<unsigned char, 8>& m, std::streamsize n) {
  static constexpr std::array<unsigned char, 8> kPng = {0x89, 'P',  'N',  'G',
                                                        0x0D, 0x0A, 0x1A, 0x0A};
  if (n >= 8 && m == kPng) return ImageFormat::kPng;
  // OpenCV's own signatures (a file OpenCV's JPEG decoder does not claim goes
  // on to the next decoder: "\xFF\xD8\x00" with "DTED" at byte 140 reached
  // GDAL's, found by scripts/fuzz.sh).
  if (n >= 3 && m[0] == 0xFF && m[1] == 0xD8 && m[2] == 0xFF) return ImageFormat::kJpeg;
  if (n >= 4 && ((m[0] == 'I' && m[1] == 'I' && (m[2] == 42 || m[2] == 43) && m[3] == 0) ||
                 (m[0] == 'M' && m[1] == 'M' && m[2] == 0 && (m[3] == 42 || m[3] == 43)))) {
    return ImageFormat::kTiff;
  }
  return ImageFormat::kOther;
}

// The format and, for PNG, JPEG and TIFF, the declared size; nullopt format
// when the file cannot be opened or is empty.
std::optional<ImageFormat> ReadHeader(const std::string& path,
                                      std::optional<ImageHeaderSize>* size) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return std::nullopt;
  std::array<unsigned char, 8> magic{};
  in.read(reinterpret_cast<char*>(magic.data()), magic.size());
  const std::streamsize n = in.gcount();
  if (n == 0) return std::nullopt;
  in.clear();
  const ImageFormat format = FormatOf(magic, n);
  if (format == ImageFormat::kPng) *size = PngSize(in);
  if (format == ImageFormat::kJpeg) *size = JpegSize(in);
  if (format == ImageFormat::kTiff) {
    const bool little = magic[0] == 'I';
    *size = TiffSize(in, little, (little ? magic[2] : magic[3]) == 43);
  }
  return format;
}

}  // namespace

std::optional<ImageHeaderSize> ReadImageHeaderSize(const std::string& path) {
  std::optional<ImageHeaderSize> size;
  ReadHeader(path, &size);
  return size;
}

const char* ImageFormatName(ImageFormat format) {
  switch (format) {
    case ImageFormat::kPng:
      return "PNG";
    case ImageFormat::kJpeg:
      return "JPEG";
    case ImageFormat::kTiff:
      return "TIFF";
    case ImageFormat::kOther:
      break;
  }
  return "image";
}

std::optional<ImageFormat> RequireDecodableSize(const std::string& path, int64_t max_pixels) {
  std::optional<ImageHeaderSize> size;
  const std::optional<ImageFormat> format = ReadHeader(path, &size);
  if (!format) return std::nullopt;  // missing or empty: the decoder says so
  if (*format == ImageFormat::kOther) {
    throw BadInput(path, "not a PNG, JPEG or TIFF image (the formats geoalign decodes)");
  }
  if (!size) {
    throw BadInput(path, std::string("the ") + ImageFormatName(*format) +
                             " header cannot be read (truncated or corrupt before the image size)");
  }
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
  // A TIFF's tile is the decoder's buffer whatever the image's size (a 120-byte
  // 8 x 6 TIFF with 16384 x 16384 tiles takes 1.1 GB and 5 s to refuse): at
  // most twice the image, or 4 megapixels for a small one, and the budget.
  const double block =
      static_cast<double>(size->block_width) * static_cast<double>(size->block_height);
  const double block_cap =
      std::min(static_cast<double>(max_pixels), std::max(2 * pixels, kMaxBlockPixels));
  if (block > block_cap) {
    throw BadInput(path, "the TIFF declares " + std::to_string(size->block_width) + " x " +
                             std::to_string(size->block_height) + "-pixel tiles for a " +
                             std::to_string(size->width) + " x " + std::to_string(size->height) +
                             " image (the decoder would allocate a whole tile)");
  }
  return format;
}

}  // namespace geoalign
