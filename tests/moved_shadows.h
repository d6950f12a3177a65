#pragma once
// Shadows as another day's sun casts them, for the register tests and the
// benchmark's "shadows" tier: the image's darkest quarter (its shadows)
// brightened where it is, and a copy moved by `shift` pixels darkened.
#include <algorithm>
#include <vector>

#include <Eigen/Core>
#include <opencv2/imgproc.hpp>

namespace geoalign::testing {

inline void MoveShadows(cv::Mat* bgr, const Eigen::Vector2d& shift) {
  cv::Mat grey;
  cv::cvtColor(*bgr, grey, cv::COLOR_BGR2GRAY);
  std::vector<uint8_t> v(grey.begin<uint8_t>(), grey.end<uint8_t>());
  std::nth_element(v.begin(), v.begin() + v.size() / 4, v.end());
  cv::Mat shadow;
  cv::threshold(grey, shadow, v[v.size() / 4], 1.0, cv::THRESH_BINARY_INV);
  shadow.convertTo(shadow, CV_32F);
  cv::GaussianBlur(shadow, shadow, cv::Size(0, 0), 2.0);
  const cv::Mat m = (cv::Mat_<double>(2, 3) << 1, 0, shift.x(), 0, 1, shift.y());
  cv::Mat moved;
  cv::warpAffine(shadow, moved, m, shadow.size());
  cv::Mat f;
  bgr->convertTo(f, CV_32FC3);
  std::vector<cv::Mat> ch;
  cv::split(f, ch);
  for (cv::Mat& c : ch) c = c.mul(1.0 + 0.8 * shadow).mul(1.0 - 0.55 * moved);
  cv::merge(ch, f);
  f.convertTo(*bgr, CV_8UC3);
}

}  // namespace geoalign::testing
