#pragma once
// A RasterSource over an image held in memory (tests, benchmarks, synthetic
// data); and the cutting of a synthetic query out of an image through a known
// satellite_from_query similarity. register/ internal (OpenCV types): for
// register/'s own use, tests and benches, which link OpenCV themselves.

#include <cstdint>

#include <opencv2/core.hpp>

#include "core/image.h"
#include "core/transforms.h"

namespace geoalign {

class MemoryRaster : public RasterSource {
 public:
  // `bgr`: CV_8UC3 or CV_8UC1; `mask` optional CV_8UC1 (255 valid).
  explicit MemoryRaster(cv::Mat bgr, cv::Mat mask = cv::Mat());
  int Width() const override { return image_.cols; }
  int Height() const override { return image_.rows; }
  RasterWindow Read(int x0, int y0, int w, int h, int out_w, int out_h) const override;
  const cv::Mat& image() const { return image_; }

 private:
  cv::Mat image_, mask_;
};

// query(x) = satellite(satellite_from_query * x), anti-aliased when the
// query is coarser than the satellite. Pixels that fall outside get mask 0.
void CutQuery(const cv::Mat& satellite_bgr, const Sim2& satellite_from_query, int width, int height,
              cv::Mat* query_bgr, cv::Mat* query_mask);

// A non-repetitive synthetic texture (multi-scale noise plus random discs,
// boxes and strokes), BGR, repeatable from `seed`: test and sample imagery.
cv::Mat ProceduralTexture(int width, int height, uint64_t seed);

}  // namespace geoalign
