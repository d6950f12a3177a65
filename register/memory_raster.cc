#include "register/memory_raster.h"

#include <cmath>

#include <opencv2/imgproc.hpp>

#include "register/image_util.h"

namespace geoalign {

MemoryRaster::MemoryRaster(cv::Mat bgr, cv::Mat mask)
    : image_(std::move(bgr)), mask_(std::move(mask)) {}

RasterWindow MemoryRaster::Read(int x0, int y0, int w, int h, int out_w, int out_h) const {
  // The window, padded with invalid pixels outside the image.
  cv::Mat win(h, w, image_.type(), cv::Scalar::all(0));
  cv::Mat mwin(h, w, CV_8U, cv::Scalar(0));
  const cv::Rect src = cv::Rect(x0, y0, w, h) & cv::Rect(0, 0, image_.cols, image_.rows);
  if (!src.empty()) {
    const cv::Rect dst(src.x - x0, src.y - y0, src.width, src.height);
    image_(src).copyTo(win(dst));
    if (mask_.empty()) {
      mwin(dst).setTo(255);
    } else {
      mask_(src).copyTo(mwin(dst));
    }
  }
  cv::Mat out = win, mout = mwin;
  if (out_w != w || out_h != h) {
    cv::resize(win, out, cv::Size(out_w, out_h), 0, 0,
               out_w < w ? cv::INTER_AREA : cv::INTER_LINEAR);
    cv::resize(mwin, mout, cv::Size(out_w, out_h), 0, 0, cv::INTER_AREA);
    cv::threshold(mout, mout, 254, 255, cv::THRESH_BINARY);
  }
  RasterWindow rw;
  rw.image = ImageU8FromMat(out);
  if (cv::countNonZero(mout) < static_cast<int>(mout.total())) rw.mask = ImageU8FromMat(mout);
  return rw;
}

void CutQuery(const cv::Mat& satellite_bgr, const Sim2& satellite_from_query, int width, int height,
              cv::Mat* query_bgr, cv::Mat* query_mask) {
  cv::Mat src = satellite_bgr;
  const double s = satellite_from_query.scale;  // satellite px per query px
  if (s > 1.2) {
    const double sigma = 0.5 * std::sqrt(s * s - 1.0);
    cv::GaussianBlur(satellite_bgr, src, cv::Size(0, 0), sigma);
  }
  const Eigen::Matrix<double, 2, 3> m = satellite_from_query.ToMatrix2x3();
  cv::Mat M(2, 3, CV_64F);
  for (int r = 0; r < 2; ++r)
    for (int c = 0; c < 3; ++c) M.at<double>(r, c) = m(r, c);
  cv::warpAffine(src, *query_bgr, M, cv::Size(width, height),
                 cv::INTER_LINEAR | cv::WARP_INVERSE_MAP, cv::BORDER_CONSTANT);
  cv::Mat ones(satellite_bgr.size(), CV_8U, cv::Scalar(255));
  cv::warpAffine(ones, *query_mask, M, cv::Size(width, height),
                 cv::INTER_NEAREST | cv::WARP_INVERSE_MAP, cv::BORDER_CONSTANT, cv::Scalar(0));
}

cv::Mat ProceduralTexture(int w, int h, uint64_t seed) {
  cv::RNG rng(seed);
  cv::Mat acc(h, w, CV_32FC3, cv::Scalar::all(0));
  for (int octave = 0; octave < 5; ++octave) {
    const int cell = 4 << octave;
    cv::Mat small(h / cell + 2, w / cell + 2, CV_32FC3);
    rng.fill(small, cv::RNG::UNIFORM, 0, 1);
    cv::Mat up;
    cv::resize(small, up, cv::Size(w + 2 * cell, h + 2 * cell), 0, 0, cv::INTER_CUBIC);
    acc += up(cv::Rect(cell, cell, w, h)) * (0.35 + 0.15 * octave);
  }
  cv::Mat img;
  cv::normalize(acc, acc, 0, 255, cv::NORM_MINMAX);
  acc.convertTo(img, CV_8UC3);
  for (int k = 0; k < w * h / 2500; ++k) {
    const cv::Point c(rng.uniform(0, w), rng.uniform(0, h));
    const cv::Scalar col(rng.uniform(0, 255), rng.uniform(0, 255), rng.uniform(0, 255));
    if (k % 3 == 0) {
      cv::circle(img, c, rng.uniform(3, 25), col, -1, cv::LINE_AA);
    } else if (k % 3 == 1) {
      cv::rectangle(img, c, c + cv::Point(rng.uniform(4, 40), rng.uniform(4, 40)), col, -1);
    } else {
      cv::line(img, c, c + cv::Point(rng.uniform(-60, 60), rng.uniform(-60, 60)), col,
               rng.uniform(1, 4), cv::LINE_AA);
    }
  }
  return img;
}

}  // namespace geoalign
