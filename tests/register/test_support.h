#pragma once
// Shared by the register tests: known-truth similarities and their errors.
#include <algorithm>
#include <filesystem>
#include <string>

#include <Eigen/Core>
#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "core/transforms.h"

namespace geoalign {

// satellite_from_query with the query centre landing on `centre`.
inline Sim2 Truth(double scale, double rotation_deg_ccw, const Eigen::Vector2d& centre, int qw,
                  int qh) {
  Sim2 s(scale, RadFromDeg(-rotation_deg_ccw), Eigen::Vector2d::Zero());
  s.translation = centre - s * Eigen::Vector2d((qw - 1) / 2.0, (qh - 1) / 2.0);
  return s;
}

// The largest distance between a and b at the query's corners and centre.
inline double MaxCornerError(const Sim2& a, const Sim2& b, int qw, int qh) {
  double e = 0;
  for (const Eigen::Vector2d& p :
       {Eigen::Vector2d(0, 0), Eigen::Vector2d(qw - 1, 0), Eigen::Vector2d(0, qh - 1),
        Eigen::Vector2d(qw - 1, qh - 1), Eigen::Vector2d((qw - 1) / 2.0, (qh - 1) / 2.0)}) {
    e = std::max(e, (a * p - b * p).norm());
  }
  return e;
}

inline std::string SharedColoradoPath() {
  return std::string(GEOALIGN_SHARED_DATA_DIR) + "/sat_colorado_z18/colorado_z18.tif";
}

// The first 1200 x 1200 px of the shared Colorado forest raster (0.46 m,
// 2560 x 2560, BGR), and the whole raster in *full when given; empty when
// ../shared/data is absent. A file that is there but unreadable fails the test.
inline cv::Mat SharedColoradoCrop(cv::Mat* full = nullptr) {
  if (!std::filesystem::exists(SharedColoradoPath())) return cv::Mat();
  const cv::Mat all = cv::imread(SharedColoradoPath(), cv::IMREAD_COLOR);
  if (all.empty()) {
    ADD_FAILURE() << "unreadable: " << SharedColoradoPath();
    return cv::Mat();
  }
  if (full) *full = all;
  return all(cv::Rect(0, 0, 1200, 1200)).clone();
}

}  // namespace geoalign
