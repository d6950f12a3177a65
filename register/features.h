#pragma once
// Local features for registration: detection with a per-area keypoint budget
// (grid-bucketed, so a wide raster does not drown the query), RootSIFT, and
// matching (ratio test + mutual check, or guided inside a window around each
// point's predicted landing point).

#include <functional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>

#include "register/options.h"

namespace geoalign {

struct FeatureSet {
  std::vector<cv::KeyPoint> keypoints;
  cv::Mat descriptors;  // CV_32F (SIFT/RootSIFT) or CV_8U (binary)
  bool binary = false;
  size_t size() const { return keypoints.size(); }
};

// Detects on `grey` (CV_8U) where `mask` != 0 (empty = everywhere), applying
// the budget. Big images are processed in overlapping tiles in parallel.
FeatureSet DetectFeatures(const cv::Mat& grey, const cv::Mat& mask, const FeatureOptions& options);

// A tile reader for images that are not held in memory at once: returns the
// grey, normalised tile [x0, x0+w) x [y0, y0+h) and its mask.
using TileReader = std::function<void(int x0, int y0, int w, int h, cv::Mat* grey, cv::Mat* mask)>;
FeatureSet DetectFeaturesTiled(int width, int height, const TileReader& read,
                               const FeatureOptions& options);

// Appends the features of `src` with indices `keep`.
FeatureSet SubsetFeatures(const FeatureSet& src, const std::vector<int>& keep);

struct Match {
  int query = 0;      // index in the query set
  int satellite = 0;  // index in the satellite set
  float distance = 0;
};

// A matcher trained on one feature set (kd-trees for float, brute force Hamming
// for binary), reusable across queries.
class FeatureIndex {
 public:
  FeatureIndex() = default;
  explicit FeatureIndex(const FeatureSet& train);
  bool empty() const { return matcher_.empty(); }
  void KnnMatch(const cv::Mat& queries, int k, std::vector<std::vector<cv::DMatch>>* out) const;

 private:
  cv::Ptr<cv::DescriptorMatcher> matcher_;
};

// Global matching: query -> satellite (trained index of `satellite`).
std::vector<Match> MatchFeatures(const FeatureSet& query, const FeatureSet& satellite,
                                 const FeatureIndex& satellite_index, const MatchOptions& options);

// Guided matching: query point i may only match satellite points within
// `radius(i)` pixels of `predicted[i]` (satellite frame). Best descriptor
// among those, ratio test among those, mutual within the windows.
std::vector<Match> GuidedMatch(const FeatureSet& query,
                               const std::vector<Eigen::Vector2d>& predicted,
                               const std::vector<double>& radius, const FeatureSet& satellite,
                               const MatchOptions& options);

}  // namespace geoalign
