#pragma once
// A generic RANSAC (in the manner of COLMAP's RANSAC<Estimator>), with a
// final least-squares refit on the inliers (RansacRefit, also used on its own
// after another sampler) and a report instead of a bool.
//
// An Estimator provides:
//   using X = ...; using Y = ...; using Model = ...;
//   static constexpr int kMinNumSamples = N;
//   bool Estimate(const std::vector<X>& x, const std::vector<Y>& y, Model* m) const;
//   double Residual(const X& x, const Y& y, const Model& m) const;  // >= 0

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numeric>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

namespace geoalign {

// The local optimisation after the sampling: a least-squares refit on all
// inliers, repeated while the inlier set grows (stopping at a refit with
// fewer inliers, which is not kept), at most max_iterations times.
struct RansacRefitOptions {
  int max_iterations = 4;
  // Keep a refit even when it has fewer inliers (then stop): a refit on a
  // wider set of correspondences than the sampled ones.
  bool accept_fewer = false;
};

struct RansacOptions {
  // Residual (in the estimator's units) under which a correspondence is an inlier.
  double max_error = 1.0;
  // Stop once this probability of having drawn an all-inlier sample is reached.
  double confidence = 0.999;
  int min_num_trials = 10;
  int max_num_trials = 10000;
  // Seed of the sampler; runs are repeatable.
  uint64_t seed = 42;
  // The refit on the inliers after the sampling.
  RansacRefitOptions refit;

  bool IsValid(std::string* error) const {
    if (!(max_error > 0)) return *error = "max_error must be > 0", false;
    if (!(confidence > 0 && confidence < 1)) return *error = "confidence must be in (0, 1)", false;
    if (min_num_trials < 1 || max_num_trials < min_num_trials) {
      return *error = "need 1 <= min_num_trials <= max_num_trials", false;
    }
    if (refit.max_iterations < 0) return *error = "refit.max_iterations must be >= 0", false;
    return true;
  }
};

template <typename Model>
struct RansacReport {
  bool success = false;
  int num_trials = 0;
  int num_inliers = 0;
  std::vector<char> inlier_mask;
  Model model{};
};

// Trials needed so that P(all-inlier sample) >= confidence.
inline int RansacRequiredTrials(int num_inliers, int num_samples, int sample_size,
                                double confidence) {
  const double ratio = static_cast<double>(num_inliers) / std::max(1, num_samples);
  const double p_good = std::pow(ratio, sample_size);
  if (p_good >= 1.0) return 1;
  if (p_good <= 0.0) return std::numeric_limits<int>::max();
  const double n = std::log(1.0 - confidence) / std::log(1.0 - p_good);
  return n > 1e9 ? std::numeric_limits<int>::max() : static_cast<int>(std::ceil(n));
}

// Marks in *mask the correspondences whose residual under `m` is at most
// max_error; returns their number.
template <typename Estimator>
int RansacCountInliers(const Estimator& estimator, const std::vector<typename Estimator::X>& x,
                       const std::vector<typename Estimator::Y>& y, double max_error,
                       const typename Estimator::Model& m, std::vector<char>* mask) {
  const int n = static_cast<int>(x.size());
  mask->resize(n);
  int count = 0;
  for (int i = 0; i < n; ++i) {
    const bool in = estimator.Residual(x[i], y[i], m) <= max_error;
    (*mask)[i] = in;
    count += in;
  }
  return count;
}

// Refits *model (with *inlier_mask holding its num_inliers inliers among x,
// y) as RansacRefitOptions says; updates both and returns the inliers' number.
// The estimator is asked for a fit of however many inliers there are: callers
// check the minimum first.
template <typename Estimator>
int RansacRefit(const Estimator& estimator, const std::vector<typename Estimator::X>& x,
                const std::vector<typename Estimator::Y>& y, double max_error,
                const RansacRefitOptions& options, typename Estimator::Model* model,
                std::vector<char>* inlier_mask, int num_inliers) {
  using Model = typename Estimator::Model;
  const int n = static_cast<int>(x.size());
  std::vector<char> mask(n);
  for (int iter = 0; iter < options.max_iterations; ++iter) {
    std::vector<typename Estimator::X> in_x;
    std::vector<typename Estimator::Y> in_y;
    for (int i = 0; i < n; ++i) {
      if ((*inlier_mask)[i]) {
        in_x.push_back(x[i]);
        in_y.push_back(y[i]);
      }
    }
    Model refit;
    if (!estimator.Estimate(in_x, in_y, &refit)) break;
    const int count = RansacCountInliers(estimator, x, y, max_error, refit, &mask);
    if (count < num_inliers && !options.accept_fewer) break;
    const bool grew = count > num_inliers;
    num_inliers = count;
    *model = refit;
    *inlier_mask = mask;
    if (!grew) break;
  }
  return num_inliers;
}

// The inliers re-chosen by the residuals' own noise: after a RANSAC whose
// fixed threshold was set for gross errors, a threshold near the noise cuts
// the tails of honest Gaussian errors, and the fit on what is left is biased
// and claims too small a scatter (15 consumer GPS fixes against a 5 m
// threshold: 1-2 honest fixes dropped, the GPS scale 0.6% off at 2.2 of its
// sigma). The threshold becomes max(min_error, sigmas x s), s being the
// robust per-axis sigma of all residuals (their median over that of a
// `dims`-dimensional unit Gaussian's norm), and the fit is made again on
// the inliers until they stop changing.
struct NoiseInlierOptions {
  int dims = 2;         // components in a residual (its norm is judged)
  double sigmas = 3.5;  // 2D: 0.2% of honest residuals beyond; 3D: 0.7%
  int max_iterations = 10;
  bool IsValid(std::string* error) const {
    if (dims < 1 || dims > 3) return *error = "dims must be 1, 2 or 3", false;
    if (!(sigmas > 0)) return *error = "sigmas must be > 0", false;
    if (max_iterations < 1) return *error = "max_iterations must be >= 1", false;
    return true;
  }
};

struct NoiseInlierReport {
  int num_inliers = 0;
  double sigma = 0.0;      // the residuals' robust per-axis sigma, last round
  double threshold = 0.0;  // the inlier threshold it gave
  int iterations = 0;
};

// *model and *inlier_mask (a fit and its inliers, e.g. from Ransac) are
// updated in place; a refit the estimator cannot make, or one left with
// fewer than kMinNumSamples inliers, stops the rounds with the last good fit.
template <typename Estimator>
NoiseInlierReport RansacInliersByNoise(const Estimator& estimator,
                                       const std::vector<typename Estimator::X>& x,
                                       const std::vector<typename Estimator::Y>& y,
                                       double min_error, const NoiseInlierOptions& options,
                                       typename Estimator::Model* model,
                                       std::vector<char>* inlier_mask) {
  using Model = typename Estimator::Model;
  // The median of the norm of a unit Gaussian in 1, 2 and 3 dimensions.
  static constexpr double kMedianNorm[] = {0.0, 0.674490, 1.177410, 1.538172};
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument("RansacInliersByNoise: " + error);
  NoiseInlierReport report;
  const int n = static_cast<int>(x.size());
  std::vector<double> residual(n), sorted;
  std::vector<char> mask(n);
  for (int iter = 0; iter < options.max_iterations; ++iter) {
    for (int i = 0; i < n; ++i) residual[i] = estimator.Residual(x[i], y[i], *model);
    sorted = residual;
    std::nth_element(sorted.begin(), sorted.begin() + n / 2, sorted.end());
    report.sigma = n > 0 ? sorted[n / 2] / kMedianNorm[options.dims] : 0.0;
    report.threshold = std::max(min_error, options.sigmas * report.sigma);
    int count = 0;
    for (int i = 0; i < n; ++i) {
      mask[i] = residual[i] <= report.threshold ? 1 : 0;
      count += mask[i];
    }
    if (mask == *inlier_mask || count < Estimator::kMinNumSamples) break;
    std::vector<typename Estimator::X> in_x;
    std::vector<typename Estimator::Y> in_y;
    for (int i = 0; i < n; ++i) {
      if (mask[i]) {
        in_x.push_back(x[i]);
        in_y.push_back(y[i]);
      }
    }
    Model refit;
    if (!estimator.Estimate(in_x, in_y, &refit)) break;
    *model = refit;
    *inlier_mask = mask;
    report.iterations = iter + 1;
  }
  report.num_inliers = static_cast<int>(std::count(inlier_mask->begin(), inlier_mask->end(), 1));
  return report;
}

template <typename Estimator>
RansacReport<typename Estimator::Model> Ransac(const RansacOptions& options,
                                               const std::vector<typename Estimator::X>& x,
                                               const std::vector<typename Estimator::Y>& y,
                                               const Estimator& estimator = Estimator()) {
  using Model = typename Estimator::Model;
  RansacReport<Model> report;
  const int n = static_cast<int>(x.size());
  constexpr int k = Estimator::kMinNumSamples;
  if (static_cast<int>(y.size()) != n || n < k) return report;

  std::mt19937_64 rng(options.seed);
  std::vector<int> indices(n);
  std::iota(indices.begin(), indices.end(), 0);
  std::vector<typename Estimator::X> sample_x(k);
  std::vector<typename Estimator::Y> sample_y(k);
  std::vector<char> mask(n);

  int best = -1;
  int needed = options.max_num_trials;
  int trial = 0;
  for (; trial < options.max_num_trials && (trial < options.min_num_trials || trial < needed);
       ++trial) {
    for (int j = 0; j < k; ++j) {  // partial Fisher-Yates
      std::uniform_int_distribution<int> pick(j, n - 1);
      std::swap(indices[j], indices[pick(rng)]);
      sample_x[j] = x[indices[j]];
      sample_y[j] = y[indices[j]];
    }
    Model m;
    if (!estimator.Estimate(sample_x, sample_y, &m)) continue;
    const int count = RansacCountInliers(estimator, x, y, options.max_error, m, &mask);
    if (count > best) {
      best = count;
      report.model = m;
      report.inlier_mask = mask;
      needed =
          std::min(options.max_num_trials, RansacRequiredTrials(count, n, k, options.confidence));
    }
  }
  report.num_trials = trial;
  if (best < k) return report;

  // Local optimisation: refit on all inliers while the inlier set grows.
  best = RansacRefit(estimator, x, y, options.max_error, options.refit, &report.model,
                     &report.inlier_mask, best);
  report.num_inliers = best;
  report.success = true;
  return report;
}

}  // namespace geoalign
