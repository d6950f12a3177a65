#pragma once
// RANSAC estimators over core's transforms (one estimator per file in spirit;
// these two are the Umeyama fits wrapped for Ransac<>).

#include <vector>

#include <Eigen/Core>

#include "core/transforms.h"
#include "core/umeyama.h"

namespace geoalign {

// dst_from_src Sim3 (or Rigid3 when estimate_scale is false) from 3D pairs.
struct Sim3Estimator {
  using X = Eigen::Vector3d;
  using Y = Eigen::Vector3d;
  using Model = Sim3;
  static constexpr int kMinNumSamples = 3;
  bool estimate_scale = true;

  bool Estimate(const std::vector<X>& x, const std::vector<Y>& y, Model* m) const {
    auto fit = EstimateSim3Umeyama(x, y, estimate_scale);
    if (!fit) return false;
    *m = *fit;
    return true;
  }
  double Residual(const X& x, const Y& y, const Model& m) const { return (m * x - y).norm(); }
};

// dst_from_src Sim2 from 2D pairs.
struct Sim2Estimator {
  using X = Eigen::Vector2d;
  using Y = Eigen::Vector2d;
  using Model = Sim2;
  static constexpr int kMinNumSamples = 2;
  bool estimate_scale = true;

  bool Estimate(const std::vector<X>& x, const std::vector<Y>& y, Model* m) const {
    auto fit = EstimateSim2Umeyama(x, y, estimate_scale);
    if (!fit) return false;
    *m = *fit;
    return true;
  }
  double Residual(const X& x, const Y& y, const Model& m) const { return (m * x - y).norm(); }
};

}  // namespace geoalign
