// Registration against known truth: synthetic warps of procedural textures
// (always) and of real satellite crops (skipped when ../shared/data is absent).
#include "register/register.h"

#include <cmath>
#include <filesystem>
#include <random>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "register/gate.h"
#include "register/image_util.h"
#include "register/memory_raster.h"
#include "register/similarity_fit.h"
#include "tests/register/test_support.h"

namespace geoalign {
namespace {

RegistrationReport RegisterCut(const cv::Mat& sat, const Sim2& truth, int qw, int qh,
                               const RegistrationHints& hints = {},
                               const RegisterOptions& options = {}) {
  cv::Mat q, m;
  CutQuery(sat, truth, qw, qh, &q, &m);
  MemoryRaster raster(sat);
  return Register(ImageU8FromMat(q), ImageU8FromMat(m), raster, hints, options);
}

const cv::Mat& Texture() {
  static const cv::Mat t = ProceduralTexture(1024, 1024, 7);
  return t;
}

TEST(Register, KnownWarpRecoveredWithinHalfPixel) {
  const int qw = 420, qh = 380;
  const Sim2 truth = Truth(0.73, 23.7, Eigen::Vector2d(530.2, 470.6), qw, qh);
  const RegistrationReport r = RegisterCut(Texture(), truth, qw, qh);
  ASSERT_TRUE(r.ok()) << r.reason;
  EXPECT_LT(MaxCornerError(r.satellite_from_query, truth, qw, qh), 0.5);
  EXPECT_NEAR(r.rotation_deg, 23.7, 0.1);
  EXPECT_NEAR(r.scale, 0.73, 0.002);
  EXPECT_GT(r.confidence, 0.5);
  EXPECT_FALSE(r.hypotheses.empty());
  EXPECT_GE(r.num_inliers, 20);
  EXPECT_FALSE(r.inliers.empty());
  for (const Correspondence& c : r.inliers) {
    EXPECT_LT((truth * c.query - c.satellite).norm(), 3.0);
  }
}

// A crop over 1.5 x verify_tile_px is detected in tiles (both cores on one
// image): the answer of the tiles is the answer of one whole image.
TEST(Register, ALargeCropVerifiedInTilesGivesTheWholeImagesAnswer) {
  const int qw = 880, qh = 860;
  const Sim2 truth = Truth(0.97, 11.0, Eigen::Vector2d(512, 511), qw, qh);
  RegisterOptions whole;
  whole.verify_tile_px = 4096;
  const RegistrationReport tiled = RegisterCut(Texture(), truth, qw, qh);
  const RegistrationReport one = RegisterCut(Texture(), truth, qw, qh, {}, whole);
  ASSERT_TRUE(tiled.ok()) << tiled.reason;
  ASSERT_TRUE(one.ok()) << one.reason;
  EXPECT_LT(MaxCornerError(tiled.satellite_from_query, truth, qw, qh), 0.5);
  EXPECT_LT(MaxCornerError(tiled.satellite_from_query, one.satellite_from_query, qw, qh), 0.3);
  EXPECT_NEAR(tiled.num_inliers, one.num_inliers, 0.05 * one.num_inliers);
  EXPECT_GT(tiled.confidence, 0.5);
  // Tiles see other features near their seams (1905 against 1904 here): the
  // crop was tiled.
  EXPECT_NE(tiled.num_inliers, one.num_inliers);
}

// The same query gives the same answer, whatever ran before it in the
// process (OpenCV's per-thread generator drives FLANN's randomised trees).
TEST(Register, TheSameQueryGivesTheSameAnswer) {
  const int qw = 400, qh = 400;
  const Sim2 truth = Truth(0.4, 141.0, Eigen::Vector2d(480.0, 520.0), qw, qh);
  cv::Mat q, m;
  CutQuery(Texture(), truth, qw, qh, &q, &m);
  cv::GaussianBlur(q, q, cv::Size(0, 0), 1.5);
  const MemoryRaster raster(Texture());
  cv::theRNG().state = 1;
  const RegistrationReport a = Register(ImageU8FromMat(q), ImageU8FromMat(m), raster, {}, {});
  cv::theRNG().state = 987654321;
  const RegistrationReport b = Register(ImageU8FromMat(q), ImageU8FromMat(m), raster, {}, {});
  ASSERT_TRUE(a.ok() && b.ok()) << a.reason << " / " << b.reason;
  EXPECT_EQ(a.num_matches, b.num_matches);
  EXPECT_EQ(a.num_inliers, b.num_inliers);
  EXPECT_EQ(a.hypotheses.size(), b.hypotheses.size());
  EXPECT_EQ(a.satellite_from_query.ToMatrix2x3(), b.satellite_from_query.ToMatrix2x3());
}

TEST(Register, EveryQuadrantRecovered) {
  const int qw = 360, qh = 360;
  for (double rot : {0.0, 90.0, 180.0, 270.0}) {
    const Sim2 truth = Truth(0.9, rot + 4.0, Eigen::Vector2d(600, 420), qw, qh);
    const RegistrationReport r = RegisterCut(Texture(), truth, qw, qh);
    ASSERT_TRUE(r.ok()) << rot << ": " << r.reason;
    EXPECT_LT(std::abs(std::remainder(r.rotation_deg - (rot + 4.0), 360.0)), 0.2) << rot;
    EXPECT_LT(MaxCornerError(r.satellite_from_query, truth, qw, qh), 1.0) << rot;
  }
}

TEST(Register, ScaleOneSixthRecovered) {
  // The query is 6x finer than the satellite: 600 query px cover 100 satellite px.
  const int q = 600;
  const Sim2 truth = Truth(1.0 / 6.0, 131.0, Eigen::Vector2d(400, 610), q, q);
  const RegistrationReport r = RegisterCut(Texture(), truth, q, q);
  ASSERT_TRUE(r.ok()) << r.reason;
  EXPECT_NEAR(r.scale / (1.0 / 6.0), 1.0, 0.01);
  EXPECT_LT((r.center_px - Eigen::Vector2d(400, 610)).norm(), 1.0);
}

TEST(Register, ScaleFourRecovered) {
  // The query is 4x coarser: 220 query px cover 880 satellite px.
  const int q = 220;
  const Sim2 truth = Truth(4.0, 305.0, Eigen::Vector2d(512, 512), q, q);
  const RegistrationReport r = RegisterCut(Texture(), truth, q, q);
  ASSERT_TRUE(r.ok()) << r.reason;
  EXPECT_NEAR(r.scale / 4.0, 1.0, 0.01);
  EXPECT_LT((r.center_px - Eigen::Vector2d(512, 512)).norm(), 3.0);
}

// A large query of a small footprint (1600 px over 104 satellite px: scale
// 1/15, under min_scale's 1/8 and its slack): searched and accepted, as a big
// render of a small flight over coarse imagery.
TEST(Register, AFootprintOfAHundredSatellitePixels) {
  const int q = 1600;
  const Sim2 truth = Truth(0.065, 31.0, Eigen::Vector2d(610.0, 430.0), q, q);
  ASSERT_LT(truth.scale, RegisterOptions().min_scale / RegisterOptions().scale_slack);
  RegisterOptions features_only;
  features_only.dense_search = false;
  const RegistrationReport r = RegisterCut(Texture(), truth, q, q, {}, features_only);
  ASSERT_TRUE(r.ok()) << r.reason;
  EXPECT_LT((r.center_px - truth * Eigen::Vector2d((q - 1) / 2.0, (q - 1) / 2.0)).norm(), 1.0);
  EXPECT_NEAR(r.scale / truth.scale, 1.0, 0.02);
  RegisterOptions floor = features_only;
  floor.min_footprint_px = 1e9;  // the old fixed floor: min_scale alone
  EXPECT_FALSE(RegisterCut(Texture(), truth, q, q, {}, floor).ok());
}

TEST(Register, QueryFromElsewhereRejected) {
  const cv::Mat other = ProceduralTexture(800, 800, 99);
  cv::Mat q, m;
  CutQuery(other, Truth(0.8, 40, Eigen::Vector2d(400, 400), 400, 400), 400, 400, &q, &m);
  MemoryRaster raster(Texture());
  const RegistrationReport r = Register(ImageU8FromMat(q), ImageU8FromMat(m), raster, {}, {});
  EXPECT_EQ(r.status, "rejected");
  EXPECT_FALSE(r.reason.empty());
  EXPECT_LT(r.confidence, 0.5);
}

TEST(Register, MaskedHolesAndAppearanceChange) {
  const int q = 400;
  const Sim2 truth = Truth(0.6, 200.0, Eigen::Vector2d(450, 560), q, q);
  cv::Mat img, mask;
  CutQuery(Texture(), truth, q, q, &img, &mask);
  // Tone change, noise, and a 35% hole marked invalid (painted white).
  img.convertTo(img, -1, 0.7, 40);
  cv::Mat noise(img.size(), img.type());
  cv::randn(noise, cv::Scalar::all(0), cv::Scalar::all(6));
  img += noise;
  cv::Rect hole(0, 0, 240, 240);
  img(hole).setTo(cv::Scalar::all(255));
  mask(hole).setTo(0);
  MemoryRaster raster(Texture());
  const RegistrationReport r = Register(ImageU8FromMat(img), ImageU8FromMat(mask), raster, {}, {});
  ASSERT_TRUE(r.ok()) << r.reason;
  EXPECT_LT(MaxCornerError(r.satellite_from_query, truth, q, q), 1.0);
  for (const Correspondence& c : r.inliers) {
    EXPECT_FALSE(c.query.x() < 236 && c.query.y() < 236) << "a feature inside the hole";
  }
}

TEST(Register, HeadingAndPriorHintsNarrowTheSearch) {
  const int q = 380;
  const Sim2 truth = Truth(0.8, 75.0, Eigen::Vector2d(380, 640), q, q);
  RegistrationHints yaw;
  yaw.rotation_deg = 72.0;  // within the tolerance
  yaw.rotation_tolerance_deg = 10;
  RegistrationReport r = RegisterCut(Texture(), truth, q, q, yaw);
  ASSERT_TRUE(r.ok()) << r.reason;
  EXPECT_EQ(r.hypotheses.front().sector_deg, 72.0);
  EXPECT_LT(MaxCornerError(r.satellite_from_query, truth, q, q), 1.0);

  RegistrationHints prior;  // the full prior: centre, heading and scale
  prior.prior_center_px = Eigen::Vector2d(380 + 25, 640 - 18);
  prior.prior_radius_px = 60;
  prior.rotation_deg = 70.0;
  prior.scale = 0.85;
  r = RegisterCut(Texture(), truth, q, q, prior);
  ASSERT_TRUE(r.ok()) << r.reason;
  EXPECT_EQ(r.mode, "prior");
  EXPECT_LT(MaxCornerError(r.satellite_from_query, truth, q, q), 1.0);

  RegistrationHints wrong = prior;  // a prior at the wrong place
  wrong.prior_center_px = Eigen::Vector2d(800, 200);
  r = RegisterCut(Texture(), truth, q, q, wrong);
  EXPECT_EQ(r.status, "rejected");
}

TEST(Register, EveryDetectorFindsARotatedQuery) {
  const int q = 360;
  const Sim2 truth = Truth(0.85, 137.0, Eigen::Vector2d(520, 500), q, q);
  for (FeatureType t : {FeatureType::kSift, FeatureType::kAkaze, FeatureType::kOrb}) {
    RegisterOptions o;
    o.features.type = t;
    const RegistrationReport r = RegisterCut(Texture(), truth, q, q, {}, o);
    ASSERT_TRUE(r.ok()) << FeatureTypeName(t) << ": " << r.reason;
    EXPECT_LT(MaxCornerError(r.satellite_from_query, truth, q, q), 1.5) << FeatureTypeName(t);
  }
}

TEST(Register, RealForestCropWithRotationAndBlur) {
  cv::Mat full;
  const cv::Mat sat = SharedColoradoCrop(&full);
  if (sat.empty()) GTEST_SKIP() << "no shared data at " << SharedColoradoPath();
  const int q = 512;
  const Sim2 truth = Truth(0.55, 251.0, Eigen::Vector2d(640, 585), q, q);
  cv::Mat img, mask;
  CutQuery(sat, truth, q, q, &img, &mask);
  cv::GaussianBlur(img, img, cv::Size(0, 0), 1.2);
  MemoryRaster raster(sat);
  RegistrationReport r = Register(ImageU8FromMat(img), ImageU8FromMat(mask), raster, {}, {});
  ASSERT_TRUE(r.ok()) << r.reason;
  EXPECT_LT((r.center_px - Eigen::Vector2d(640, 585)).norm(), 1.5);
  EXPECT_NEAR(r.scale / 0.55, 1.0, 0.01);

  // A look-alike forest patch from outside the crop is not in the raster.
  const Sim2 away = Truth(0.55, 10.0, Eigen::Vector2d(1900, 1800), q, q);
  CutQuery(full, away, q, q, &img, &mask);
  r = Register(ImageU8FromMat(img), ImageU8FromMat(mask), raster, {}, {});
  EXPECT_EQ(r.status, "rejected") << "accepted an impostor at " << r.center_px.transpose()
                                  << ": inliers " << r.num_inliers << " of " << r.num_matches
                                  << ", dense " << r.dense_score << ", second "
                                  << r.second_best_ratio;
}

TEST(ConfidenceGate, TermsAreHalfAtTheirThresholds) {
  RegisterOptions o;
  RegistrationReport r;
  r.num_inliers = o.min_inliers;
  r.inlier_ratio = 0.9;
  r.coverage = 0.9;
  r.second_best_ratio = 0.0;
  r.residual_px = 0.1;
  r.dense_score = 0.9;
  r.scale = 1.0;
  r.log10_nfa = -30;  // far under the a-contrario threshold (its term ~1)
  ApplyConfidenceGate(o, {}, GateInputsOf(r), &r);
  EXPECT_NEAR(r.confidence_terms["inliers"], 0.5, 1e-12);
  EXPECT_NEAR(r.confidence, 0.5, 1e-12);
  {
    RegistrationReport d = r;
    d.num_inliers = 200;
    d.dense_score = o.min_dense_score;  // the warped query does not look like the satellite
    ApplyConfidenceGate(o, {}, GateInputsOf(d), &d);
    EXPECT_NEAR(d.confidence_terms["dense"], 0.5, 1e-12);
    d.dense_score = 0.5 * o.min_dense_score;
    ApplyConfidenceGate(o, {}, GateInputsOf(d), &d);
    EXPECT_EQ(d.status, "rejected");
    EXPECT_NE(d.reason.find("dense agreement"), std::string::npos) << d.reason;
  }
  r.num_inliers = 200;
  r.second_best_ratio = o.max_second_ratio + 0.01;  // ambiguous
  ApplyConfidenceGate(o, {}, GateInputsOf(r), &r);
  EXPECT_EQ(r.status, "rejected");
  EXPECT_NE(r.reason.find("ambiguous"), std::string::npos) << r.reason;
  r.second_best_ratio = 0.1;
  ApplyConfidenceGate(o, {}, GateInputsOf(r), &r);
  EXPECT_EQ(r.status, "ok");
  RegistrationHints h;
  h.scale = 3.0;  // the found scale 1.0 is implausible under this hint
  ApplyConfidenceGate(o, h, GateInputsOf(r), &r);
  EXPECT_EQ(r.status, "rejected");
}

TEST(SimilarityFit, HuberRefinementIgnoresAnOutlier) {
  const Sim2 truth(1.7, 0.4, Eigen::Vector2d(10, -3));
  std::vector<Eigen::Vector2d> a, b;
  std::mt19937 rng(3);
  std::normal_distribution<double> n(0, 0.2);
  for (int i = 0; i < 40; ++i) {
    a.emplace_back(i * 7 % 50, i * 13 % 37);
    b.push_back(truth * a.back() + Eigen::Vector2d(n(rng), n(rng)));
  }
  b[5] += Eigen::Vector2d(30, 0);
  SimilarityFit fit = FitSimilarityRansac(a, b, 2.0, 500, 1);
  ASSERT_TRUE(fit.success);
  EXPECT_EQ(fit.num_inliers, 39);
  ASSERT_TRUE(RefineSimilarityCeres(a, b, 1.0, 2.0, &fit));
  EXPECT_NEAR(fit.target_from_source.scale, 1.7, 0.01);
  EXPECT_NEAR(fit.target_from_source.angle_rad, 0.4, 0.005);
}

TEST(Options, InvalidOptionsAreRefused) {
  RegisterOptions o;
  std::string e;
  EXPECT_TRUE(o.IsValid(&e));
  o.max_second_ratio = 1.5;
  EXPECT_FALSE(o.IsValid(&e));
  RegistrationHints h;
  h.prior_center_px = Eigen::Vector2d(1, 2);
  EXPECT_FALSE(h.IsValid(&e));  // no radius
}

}  // namespace
}  // namespace geoalign
