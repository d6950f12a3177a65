#pragma once
// Robust 4-DoF similarity fits between point sets: RANSAC (OpenCV's
// estimateAffinePartial2D samples; core's RansacRefit refits on the inliers)
// and refinement of the inliers with Ceres (Huber loss).

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "core/transforms.h"

namespace geoalign {

struct SimilarityFit {
  bool success = false;
  Sim2 target_from_source;
  std::vector<char> inlier_mask;
  int num_inliers = 0;
  double rms_px = 0;  // RMS residual of the inliers, target pixels
};

// RANSAC similarity with `threshold_px` in the target frame, then a
// least-squares refit on the inliers while they grow (core/ransac.h
// RansacRefit, at most 3 times). The sampling stays OpenCV's
// (estimateAffinePartial2D: its RNG, 2-point subsets and Levenberg-Marquardt
// polish), which core's Ransac does not reproduce.
SimilarityFit FitSimilarityRansac(const std::vector<Eigen::Vector2d>& source,
                                  const std::vector<Eigen::Vector2d>& target, double threshold_px,
                                  int max_trials, uint64_t seed);

// The inliers of `target_from_source` at `threshold_px` (mask, number, RMS);
// success when there are at least 3.
SimilarityFit RelabelSimilarity(const std::vector<Eigen::Vector2d>& source,
                                const std::vector<Eigen::Vector2d>& target,
                                const Sim2& target_from_source, double threshold_px);

// Levenberg-Marquardt (Ceres) over the inliers of `fit` with a Huber loss of
// width `huber_px`, starting at fit->target_from_source; then re-labels the
// inliers at `threshold_px` and updates rms_px. Returns false when Ceres fails
// (the fit is then unchanged).
bool RefineSimilarityCeres(const std::vector<Eigen::Vector2d>& source,
                           const std::vector<Eigen::Vector2d>& target, double huber_px,
                           double threshold_px, SimilarityFit* fit);

// Robust fit with Ceres alone (Huber), from an initial guess; used in prior mode
// where the guess is good. Optionally keeps the scale fixed.
SimilarityFit FitSimilarityHuber(const std::vector<Eigen::Vector2d>& source,
                                 const std::vector<Eigen::Vector2d>& target, const Sim2& initial,
                                 double huber_px, double threshold_px, bool fix_scale);

// The 1-sigma uncertainty of a similarity y = [a -b; b a] x + t, from the
// covariance of its parameters (a, b, tx, ty), at one source point.
struct SimilarityUncertainty {
  bool success = false;
  // Per axis: the square root of the mean of the two axes' variances of the
  // point's image (target pixels).
  double point_sigma_px = 0;
  double scale_sigma_rel = 0;  // of the scale, relative
  double rotation_sigma_deg = 0;
};

// Propagates `covariance` of (a, b, tx, ty) at `model` to the image of
// `source_point`, the scale sqrt(a^2 + b^2) and the angle atan2(b, a).
SimilarityUncertainty PropagateSimilarityCovariance(const Eigen::Matrix4d& covariance,
                                                    const Sim2& model,
                                                    const Eigen::Vector2d& source_point);

// The covariance of (a, b, tx, ty) of the least-squares similarity fit of
// `target` from `source` (the refinement's problem, without its loss) at
// `model`: ceres::Covariance of the Jacobian, times the residual variance
// RSS / (2n - 4). False when there are fewer than 3 pairs or the problem is
// rank deficient.
bool SimilarityFitCovariance(const std::vector<Eigen::Vector2d>& source,
                             const std::vector<Eigen::Vector2d>& target, const Sim2& model,
                             Eigen::Matrix4d* covariance);

}  // namespace geoalign
