#pragma once
// A plain 8-bit image and a raster-source interface, so that stages can
// exchange pixels without sharing a third-party type: georef/ implements
// RasterSource with GDAL (windowed reads, overviews), register/ consumes it
// with OpenCV, neither depending on the other.

#include <cstdint>
#include <vector>

namespace geoalign {

// Interleaved, row-major, 8 bits per channel.
struct ImageU8 {
  int width = 0;
  int height = 0;
  int channels = 0;
  std::vector<uint8_t> data;

  ImageU8() = default;
  ImageU8(int w, int h, int c, uint8_t fill = 0)
      : width(w), height(h), channels(c), data(static_cast<size_t>(w) * h * c, fill) {}
  bool empty() const { return data.empty(); }
  uint8_t* Pixel(int x, int y) { return &data[(static_cast<size_t>(y) * width + x) * channels]; }
  const uint8_t* Pixel(int x, int y) const {
    return &data[(static_cast<size_t>(y) * width + x) * channels];
  }
};

struct RasterWindow {
  ImageU8 image;  // 1 (grey) or 3 (RGB) channels
  ImageU8 mask;   // 1 channel, 255 where the raster has data; empty = all valid
};

class RasterSource {
 public:
  virtual ~RasterSource() = default;
  virtual int Width() const = 0;  // full-resolution pixels
  virtual int Height() const = 0;
  // The window [x0, x0 + w) x [y0, y0 + h) of the full-resolution raster,
  // resampled (area average, overviews where present) to out_w x out_h.
  // Parts outside the raster are masked out.
  virtual RasterWindow Read(int x0, int y0, int w, int h, int out_w, int out_h) const = 0;
};

}  // namespace geoalign
