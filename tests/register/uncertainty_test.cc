// The registration's error bars (register/similarity_fit.h): the covariance
// of a similarity fit against the spread of fits of generated noisy matches,
// its shrinking with more matches, and a registration's report carrying it.
#include <cmath>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "register/image_util.h"
#include "register/memory_raster.h"
#include "register/register.h"
#include "register/similarity_fit.h"
#include "tests/register/test_support.h"

namespace geoalign {
namespace {

struct Spread {
  double predicted_centre_px = 0, observed_centre_px = 0;
  double predicted_scale_rel = 0, observed_scale_rel = 0;
  double predicted_rotation_deg = 0, observed_rotation_deg = 0;
};

// n matches over a 600 x 400 query mapped by `truth`, the targets moved by
// Gaussian noise of noise_px per axis, fitted `trials` times.
Spread FitSpread(int n, double noise_px, int trials) {
  const Sim2 truth(0.45, 0.7, Eigen::Vector2d(300, 200));
  const Eigen::Vector2d centre(299.5, 199.5);
  std::mt19937_64 rng(1234 + n);
  std::uniform_real_distribution<double> ux(0, 599), uy(0, 399);
  std::normal_distribution<double> noise(0, noise_px);
  Spread out;
  double sc = 0, ss = 0, sr = 0;
  for (int t = 0; t < trials; ++t) {
    std::vector<Eigen::Vector2d> src, dst;
    for (int i = 0; i < n; ++i) {
      src.emplace_back(ux(rng), uy(rng));
      dst.push_back(truth * src.back() + Eigen::Vector2d(noise(rng), noise(rng)));
    }
    const SimilarityFit fit = FitSimilarityHuber(src, dst, truth, 1e6, 1e6, false);
    EXPECT_TRUE(fit.success);
    Eigen::Matrix4d cov;
    EXPECT_TRUE(SimilarityFitCovariance(src, dst, fit.target_from_source, &cov));
    const SimilarityUncertainty u =
        PropagateSimilarityCovariance(cov, fit.target_from_source, centre);
    EXPECT_TRUE(u.success);
    out.predicted_centre_px += u.point_sigma_px / trials;
    out.predicted_scale_rel += u.scale_sigma_rel / trials;
    out.predicted_rotation_deg += u.rotation_sigma_deg / trials;
    sc += (fit.target_from_source * centre - truth * centre).squaredNorm() / 2;
    ss += std::pow(fit.target_from_source.scale / truth.scale - 1, 2);
    sr += std::pow(DegFromRad(fit.target_from_source.angle_rad - truth.angle_rad), 2);
  }
  out.observed_centre_px = std::sqrt(sc / trials);
  out.observed_scale_rel = std::sqrt(ss / trials);
  out.observed_rotation_deg = std::sqrt(sr / trials);
  return out;
}

TEST(SimilarityFitCovariance, MatchesTheSpreadOfFitsOfNoisyMatches) {
  const Spread s = FitSpread(60, 1.5, 300);
  // Per axis, the centre of n matches with noise sigma: about sigma / sqrt(n).
  EXPECT_NEAR(s.predicted_centre_px, 1.5 / std::sqrt(60.0), 0.3 * 1.5 / std::sqrt(60.0));
  EXPECT_NEAR(s.predicted_centre_px / s.observed_centre_px, 1.0, 0.2);
  EXPECT_NEAR(s.predicted_scale_rel / s.observed_scale_rel, 1.0, 0.2);
  EXPECT_NEAR(s.predicted_rotation_deg / s.observed_rotation_deg, 1.0, 0.2);
}

TEST(SimilarityFitCovariance, ShrinksWithMoreMatches) {
  const Spread few = FitSpread(40, 1.0, 40), many = FitSpread(640, 1.0, 40);
  // Sixteen times the matches: a quarter of the sigma.
  EXPECT_NEAR(many.predicted_centre_px / few.predicted_centre_px, 0.25, 0.05);
  EXPECT_NEAR(many.predicted_scale_rel / few.predicted_scale_rel, 0.25, 0.05);
  EXPECT_NEAR(many.predicted_rotation_deg / few.predicted_rotation_deg, 0.25, 0.05);
  std::vector<Eigen::Vector2d> two = {{0, 0}, {1, 1}};
  Eigen::Matrix4d cov;
  EXPECT_FALSE(SimilarityFitCovariance(two, two, Sim2(), &cov));
}

TEST(Register, AnAcceptedAnswerCarriesItsUncertainty) {
  const cv::Mat sat = ProceduralTexture(900, 900, 11);
  const int q = 400;
  const Sim2 truth = Truth(0.6, 37.0, Eigen::Vector2d(450, 430), q, q);
  cv::Mat query, mask;
  CutQuery(sat, truth, q, q, &query, &mask);
  MemoryRaster raster(sat);
  const RegistrationReport r =
      Register(ImageU8FromMat(query), ImageU8FromMat(mask), raster, {}, {});
  ASSERT_TRUE(r.ok()) << r.reason;
  ASSERT_TRUE(r.uncertainty.valid);
  EXPECT_FALSE(r.uncertainty.method.empty());
  // Hundreds of inliers with sub-pixel residuals: a few hundredths of a pixel
  // at the centre, and the answer's error of that order (within 10 sigma and
  // half a pixel).
  EXPECT_GT(r.uncertainty.center_sigma_px, 0.0);
  EXPECT_LT(r.uncertainty.center_sigma_px, 0.5);
  EXPECT_LT((r.center_px - truth * Eigen::Vector2d((q - 1) / 2.0, (q - 1) / 2.0)).norm(),
            std::max(0.5, 10 * r.uncertainty.center_sigma_px));
  EXPECT_GT(r.uncertainty.scale_sigma_rel, 0.0);
  EXPECT_LT(r.uncertainty.scale_sigma_rel, 0.01);
  EXPECT_GT(r.uncertainty.rotation_sigma_deg, 0.0);
  EXPECT_LT(r.uncertainty.rotation_sigma_deg, 0.5);
}

}  // namespace
}  // namespace geoalign
