#pragma once
// Points as splats: a PointCloud turned into Gaussians whose size follows
// the local point spacing (k nearest neighbours, nanoflann kd-tree), with a
// high opacity, so that even a sparse model renders as a closed image where
// it has data. Optionally flattened along the local normal (PCA of the
// neighbours) so that ground points become discs and wall points thin
// vertical sheets seen from above.

#include <string>

#include "core/scene.h"

namespace geoalign {

struct PointSplatOptions {
  int num_neighbors = 8;         // k of the spacing estimate (1..32)
  double scale_factor = 0.6;     // sigma = factor * mean distance to the k nearest
  double max_scale_ratio = 4.0;  // sigma <= this x the median sigma (isolated points)
  double min_scale = 0.0;        // sigma >= this (model units), e.g. half the render GSD
  bool flatten = true;           // thin along the normal where the neighbourhood is planar
  double planarity = 0.1;        // planar when smallest/middle PCA eigenvalue < this
  double flatten_ratio = 0.15;   // normal-axis sigma / tangent sigma when planar
  float opacity = 0.98f;         // sigmoid(opacity logit) of every splat
  Eigen::Vector3f default_color = Eigen::Vector3f(0.6f, 0.6f, 0.6f);  // points without colour
  int num_threads = 0;                                                // 0 = all cores
  bool IsValid(std::string* error) const;
};

struct PointSplatReport {
  size_t num_points = 0;
  double median_sigma = 0;  // model units
  size_t num_flattened = 0;
  size_t num_capped = 0;  // sigmas reduced to max_scale_ratio x the median
  double time_s = 0;
};

// Degree-0 splats (origin = the cloud's origin plus its rounded mean, positions relative to it, so
// float keeps precision). Throws std::invalid_argument for invalid options or inconsistent arrays;
// an empty cloud gives no splats.
GaussianSplats SplatsFromPoints(const PointCloud& cloud, const PointSplatOptions& options,
                                PointSplatReport* report = nullptr);

}  // namespace geoalign
