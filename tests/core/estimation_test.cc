#include <random>

#include <gtest/gtest.h>

#include "core/estimators.h"
#include "core/ransac.h"
#include "core/umeyama.h"

namespace geoalign {
namespace {

Sim3 TrueSim3() {
  return Sim3(
      2.5, Eigen::Quaterniond(Eigen::AngleAxisd(0.7, Eigen::Vector3d(0.2, -0.5, 1).normalized())),
      Eigen::Vector3d(100, -40, 12));
}

TEST(Umeyama, RecoversSim3FromNoisyPoints) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-10, 10);
  std::normal_distribution<double> noise(0, 0.01);
  const Sim3 truth = TrueSim3();
  std::vector<Eigen::Vector3d> src, dst;
  for (int i = 0; i < 200; ++i) {
    const Eigen::Vector3d x(u(rng), u(rng), u(rng));
    src.push_back(x);
    dst.push_back(truth * x + Eigen::Vector3d(noise(rng), noise(rng), noise(rng)));
  }
  const auto fit = EstimateSim3Umeyama(src, dst);
  ASSERT_TRUE(fit.has_value());
  EXPECT_NEAR(fit->scale, 2.5, 1e-3);
  EXPECT_LT(fit->rotation.angularDistance(truth.rotation), 1e-3);
  EXPECT_LT((fit->translation - truth.translation).norm(), 0.02);
}

TEST(Umeyama, RigidFitKeepsUnitScale) {
  const Sim3 truth(1.0, TrueSim3().rotation, Eigen::Vector3d(1, 2, 3));
  std::vector<Eigen::Vector3d> src = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  std::vector<Eigen::Vector3d> dst;
  for (const auto& x : src) dst.push_back(truth * x);
  const auto fit = EstimateSim3Umeyama(src, dst, /*estimate_scale=*/false);
  ASSERT_TRUE(fit.has_value());
  EXPECT_DOUBLE_EQ(fit->scale, 1.0);
  EXPECT_LT((fit->translation - Eigen::Vector3d(1, 2, 3)).norm(), 1e-12);
}

TEST(Umeyama, RejectsDegenerateInput) {
  std::vector<Eigen::Vector3d> line = {{0, 0, 0}, {1, 1, 1}, {2, 2, 2}, {3, 3, 3}};
  EXPECT_FALSE(EstimateSim3Umeyama(line, line).has_value());
  EXPECT_FALSE(EstimateSim3Umeyama({{0, 0, 0}, {1, 0, 0}}, {{0, 0, 0}, {1, 0, 0}}).has_value());
}

TEST(Umeyama, Sim2Literal) {
  // Unit square scaled by 2, turned 90 degrees, shifted by (5, 5).
  std::vector<Eigen::Vector2d> src = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
  std::vector<Eigen::Vector2d> dst = {{5, 5}, {5, 7}, {3, 7}, {3, 5}};
  const auto fit = EstimateSim2Umeyama(src, dst);
  ASSERT_TRUE(fit.has_value());
  EXPECT_NEAR(fit->scale, 2.0, 1e-12);
  EXPECT_NEAR(fit->angle_rad, 1.5707963267948966, 1e-12);
  EXPECT_NEAR(fit->translation.x(), 5.0, 1e-12);
  EXPECT_NEAR(fit->translation.y(), 5.0, 1e-12);
}

TEST(Ransac, RecoversSim3With40PercentOutliers) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-50, 50);
  std::normal_distribution<double> noise(0, 0.05);
  const Sim3 truth = TrueSim3();
  std::vector<Eigen::Vector3d> src, dst;
  std::vector<bool> is_outlier;
  for (int i = 0; i < 500; ++i) {
    const Eigen::Vector3d x(u(rng), u(rng), u(rng));
    const bool outlier = i % 5 < 2;  // 40%
    src.push_back(x);
    const Eigen::Vector3d wild = Eigen::Vector3d(u(rng), u(rng), u(rng)) * 3;
    const Eigen::Vector3d good = truth * x + Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
    dst.push_back(outlier ? wild : good);
    is_outlier.push_back(outlier);
  }
  RansacOptions options;
  options.max_error = 0.5;
  std::string error;
  ASSERT_TRUE(options.IsValid(&error)) << error;
  const auto report = Ransac<Sim3Estimator>(options, src, dst);
  ASSERT_TRUE(report.success);
  EXPECT_NEAR(report.model.scale, 2.5, 2e-3);
  EXPECT_LT(report.model.rotation.angularDistance(truth.rotation), 2e-3);
  EXPECT_LT((report.model.translation - truth.translation).norm(), 0.1);
  int wrong = 0;
  for (int i = 0; i < 500; ++i) wrong += (report.inlier_mask[i] != 0) == is_outlier[i];
  EXPECT_LE(wrong, 2);
  EXPECT_EQ(report.num_inliers, 300);
  EXPECT_LT(report.num_trials, 200);  // the adaptive stop works
}

TEST(Ransac, FailsWithTooFewPoints) {
  const auto report = Ransac<Sim3Estimator>(RansacOptions(), {{0, 0, 0}}, {{0, 0, 0}});
  EXPECT_FALSE(report.success);
}

TEST(Ransac, RequiredTrials) {
  EXPECT_EQ(RansacRequiredTrials(100, 100, 3, 0.999), 1);
  // 50% inliers, 2 samples, 99%: log(0.01)/log(0.75) = 16.008 -> 17.
  EXPECT_EQ(RansacRequiredTrials(50, 100, 2, 0.99), 17);
}

// Points on a line y = 0 (x = 0..9) mapped by a shift of (1, 0), the last
// three moved off by 5; the identity as the first model.
struct RefitCase {
  std::vector<Eigen::Vector2d> src, dst;
  RefitCase() {
    for (int i = 0; i < 10; ++i) {
      src.emplace_back(i, 0);
      dst.emplace_back(i + 1 + (i >= 7 ? 5 : 0), 0);
    }
  }
};

TEST(RansacRefit, RefitsWhileTheInliersGrow) {
  const RefitCase c;
  const Sim2Estimator estimator;
  // A model close to the truth: (x + 1.2): with threshold 0.5 all 7 good points are in.
  Sim2 model(1.0, 0.0, Eigen::Vector2d(1.2, 0));
  std::vector<char> mask;
  const int n0 = RansacCountInliers(estimator, c.src, c.dst, 0.5, model, &mask);
  EXPECT_EQ(n0, 7);
  const int n = RansacRefit(estimator, c.src, c.dst, 0.5, RansacRefitOptions(), &model, &mask, n0);
  EXPECT_EQ(n, 7);
  EXPECT_NEAR(model.translation.x(), 1.0, 1e-9);
  EXPECT_NEAR(model.scale, 1.0, 1e-9);
  for (int i = 0; i < 10; ++i) EXPECT_EQ(mask[i] != 0, i < 7) << i;
}

TEST(RansacRefit, StopsAtFewerInliersUnlessAskedToKeepThem) {
  const RefitCase c;
  const Sim2Estimator estimator;
  // All ten marked inliers of the identity's model: the least-squares refit
  // on them (pulled by the three moved points) keeps fewer at 0.5.
  const Sim2 start(1.0, 0.0, Eigen::Vector2d(1, 0));
  std::vector<char> all(10, 1);
  Sim2 model = start;
  std::vector<char> mask = all;
  int n = RansacRefit(estimator, c.src, c.dst, 0.5, RansacRefitOptions(), &model, &mask, 10);
  EXPECT_EQ(n, 10);  // not kept: the model and mask are unchanged
  EXPECT_EQ(model.translation.x(), 1.0);
  EXPECT_EQ(mask, all);
  RansacRefitOptions keep;
  keep.max_iterations = 1;
  keep.accept_fewer = true;
  n = RansacRefit(estimator, c.src, c.dst, 0.5, keep, &model, &mask, 10);
  EXPECT_LT(n, 10);  // kept, once
  EXPECT_NE(model.translation.x(), 1.0);
}

TEST(Ransac, RecoversSim2With30PercentOutliers) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-100, 100);
  const Sim2 truth(0.5, 1.1, Eigen::Vector2d(30, -7));
  std::vector<Eigen::Vector2d> src, dst;
  for (int i = 0; i < 200; ++i) {
    const Eigen::Vector2d x(u(rng), u(rng));
    src.push_back(x);
    dst.push_back(i % 10 < 3 ? Eigen::Vector2d(u(rng), u(rng)) : truth * x);
  }
  RansacOptions options;
  options.max_error = 0.5;
  const auto report = Ransac<Sim2Estimator>(options, src, dst);
  ASSERT_TRUE(report.success);
  EXPECT_NEAR(report.model.scale, 0.5, 1e-9);
  EXPECT_NEAR(report.model.angle_rad, 1.1, 1e-9);
  EXPECT_GE(report.num_inliers, 140);
}

TEST(RansacOptions, Validation) {
  RansacOptions o;
  std::string error;
  o.max_error = -1;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_EQ(error, "max_error must be > 0");
}

// 15 points of a 2D similarity with Gaussian errors of 2 per axis and one
// gross error of 40; a 5 threshold (2.5 sigmas) drops honest points, the
// noise's own threshold keeps all but the gross one and gives the sigma.
TEST(RansacInliersByNoise, KeepsHonestTailsAndDropsTheGrossError) {
  int runs_with_dropped_honest = 0, runs_all_honest_kept = 0;
  double sigma_sum = 0.0;
  for (int seed = 0; seed < 40; ++seed) {
    std::mt19937 rng(seed);
    std::normal_distribution<double> noise(0.0, 2.0);
    std::uniform_real_distribution<double> u(-100, 100);
    const Sim2 truth(1.5, 0.4, Eigen::Vector2d(10, -3));
    std::vector<Eigen::Vector2d> src, dst;
    for (int i = 0; i < 15; ++i) {
      src.emplace_back(u(rng), u(rng));
      dst.push_back(truth * src.back() + Eigen::Vector2d(noise(rng), noise(rng)));
    }
    dst[7] += Eigen::Vector2d(40, 0);
    RansacOptions options;
    options.max_error = 5.0;
    auto fit = Ransac<Sim2Estimator>(options, src, dst);
    ASSERT_TRUE(fit.success);
    if (fit.num_inliers < 14) ++runs_with_dropped_honest;
    const NoiseInlierReport r = RansacInliersByNoise(
        Sim2Estimator(), src, dst, 5.0, NoiseInlierOptions(), &fit.model, &fit.inlier_mask);
    EXPECT_EQ(fit.inlier_mask[7], 0) << seed;
    EXPECT_GE(r.threshold, 5.0);
    EXPECT_EQ(r.num_inliers,
              std::count(fit.inlier_mask.begin(), fit.inlier_mask.end(), static_cast<char>(1)));
    if (r.num_inliers == 14) ++runs_all_honest_kept;
    sigma_sum += r.sigma;
  }
  EXPECT_GE(runs_with_dropped_honest, 10);  // the fixed threshold's bias, shown
  EXPECT_GE(runs_all_honest_kept, 36);
  EXPECT_NEAR(sigma_sum / 40, 2.0, 0.3);
}

// Noise below the threshold: nothing changes.
TEST(RansacInliersByNoise, LeavesAFitWithinItsThresholdAlone) {
  const RefitCase c;
  Sim2 model(1.0, 0.0, Eigen::Vector2d(1, 0));
  std::vector<char> mask;
  RansacCountInliers(Sim2Estimator(), c.src, c.dst, 0.5, model, &mask);
  const std::vector<char> before = mask;
  const NoiseInlierReport r =
      RansacInliersByNoise(Sim2Estimator(), c.src, c.dst, 0.5, NoiseInlierOptions(), &model, &mask);
  EXPECT_EQ(r.num_inliers, 7);
  EXPECT_EQ(mask, before);
  EXPECT_EQ(r.iterations, 0);
  EXPECT_NEAR(model.translation.x(), 1.0, 1e-12);
  std::string error;
  NoiseInlierOptions bad;
  bad.dims = 4;
  EXPECT_FALSE(bad.IsValid(&error));
  EXPECT_THROW(RansacInliersByNoise(Sim2Estimator(), c.src, c.dst, 0.5, bad, &model, &mask),
               std::invalid_argument);
}

}  // namespace
}  // namespace geoalign
