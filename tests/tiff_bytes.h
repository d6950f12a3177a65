#pragma once
// Tiny TIFF files for the tests of the image size checks (core/image_header).

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

namespace geoalign::testing {

// A one-strip 8-bit grey TIFF (classic, or BigTIFF) declaring `w` x `h`, with
// `tile` x `tile` tiles instead when `tile` > 0; 16 bytes of pixels.
inline std::string TiffBytes(bool little, uint32_t w, uint32_t h, uint32_t tile = 0,
                             bool big = false) {
  std::string s = little ? "II" : "MM";
  auto put = [&](uint64_t v, int bytes) {
    for (int i = 0; i < bytes; ++i) {
      s.push_back(static_cast<char>((v >> (8 * (little ? i : bytes - 1 - i))) & 0xFF));
    }
  };
  put(big ? 43 : 42, 2);
  if (big) {
    put(8, 2);
    put(0, 2);
  }
  put(big ? 16 : 8, big ? 8 : 4);  // the first IFD, right after the header
  std::vector<std::pair<uint16_t, uint32_t>> tags = {{256, w}, {257, h}, {258, 8},
                                                     {259, 1}, {262, 1}, {277, 1}};
  if (tile > 0) {
    tags.insert(tags.end(), {{322, tile}, {323, tile}, {324, 0}, {325, 16}});
  } else {
    tags.insert(tags.end(), {{273, 0}, {278, h}, {279, 16}});
  }
  const int entry = big ? 20 : 12;
  const uint64_t pixels = (big ? 16 + 8 : 8 + 2) + entry * tags.size() + (big ? 8 : 4);
  put(tags.size(), big ? 8 : 2);
  for (const auto& [tag, value] : tags) {
    put(tag, 2);
    put(4, 2);  // LONG
    put(1, big ? 8 : 4);
    put(tag == 273 || tag == 324 ? pixels : value, big ? 8 : 4);
  }
  put(0, big ? 8 : 4);  // no next IFD
  s.append(16, '\x55');
  return s;
}

}  // namespace geoalign::testing
