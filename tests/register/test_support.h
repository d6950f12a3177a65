#pragma once
// Shared by the register tests: known-truth similarities and their errors.
#include <algorithm>
#include <filesystem>
#include <string>

#include <Eigen/Core>
#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "core/transforms.h"
#include "tests/register/known_truth.h"

namespace geoalign {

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
