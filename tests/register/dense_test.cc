// The dense stage against known truth: orientation fields, their FFT
// correlation and Ceres alignment on generated images, and whole
// registrations across a contrast inversion (generated) and across NAIP
// years and bands (real, skipped when ../shared/data is absent).
#include <cmath>
#include <filesystem>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "register/dense_search.h"
#include "register/gate.h"
#include "register/image_util.h"
#include "register/memory_raster.h"
#include "register/orientation_field.h"
#include "register/register.h"
#include "tests/moved_shadows.h"
#include "tests/register/test_support.h"

namespace geoalign {
namespace {

cv::Mat Grey(const cv::Mat& bgr) {
  cv::Mat g;
  cv::cvtColor(bgr, g, cv::COLOR_BGR2GRAY);
  return g;
}

const cv::Mat& Texture() {
  static const cv::Mat t = ProceduralTexture(768, 768, 11);
  return t;
}

TEST(OrientationField, IgnoresContrastPolarityAndTones) {
  const cv::Mat g = Grey(Texture());
  const cv::Mat f = ComputeOrientationField(g, cv::Mat(), 1.0, 2.0);
  cv::Mat inverted = 255 - g, toned;
  g.convertTo(toned, CV_8U, 0.5, 60);
  const cv::Mat fi = ComputeOrientationField(inverted, cv::Mat(), 1.0, 2.0);
  const cv::Mat ft = ComputeOrientationField(toned, cv::Mat(), 1.0, 2.0);
  EXPECT_LT(cv::norm(f, fi, cv::NORM_INF), 1e-4);
  // A tone change only moves the energy floor of flat areas.
  EXPECT_GT(FieldAgreement(f, ft, Sim2()), 0.98);
  EXPECT_GT(FieldAgreement(f, fi, Sim2()), 0.999);
  // Vectors lie in the unit disc; masked pixels are zero.
  std::vector<cv::Mat> p;
  cv::split(f, p);
  cv::Mat m2 = p[0].mul(p[0]) + p[1].mul(p[1]);
  double mx;
  cv::minMaxLoc(m2, nullptr, &mx);
  EXPECT_LE(mx, 1.0 + 1e-5);
  cv::Mat mask(g.size(), CV_8U, cv::Scalar(255));
  mask(cv::Rect(0, 0, 300, 768)).setTo(0);
  const cv::Mat fm = ComputeOrientationField(g, mask, 1.0, 2.0);
  EXPECT_EQ(cv::norm(fm(cv::Rect(0, 0, 300, 768)), cv::NORM_INF), 0.0);
  // Unrelated structure agrees about 0.
  const cv::Mat other =
      ComputeOrientationField(Grey(ProceduralTexture(768, 768, 12)), cv::Mat(), 1.0, 2.0);
  EXPECT_LT(std::abs(FieldAgreement(f, other, Sim2())), 0.1);
}

TEST(FieldCorrelator, FindsAnInvertedTemplateAtItsPlace) {
  const cv::Mat g = Grey(Texture());
  const cv::Mat ref = ComputeOrientationField(g, cv::Mat(), 1.0, 1.5);
  // A disc of radius 40 around (500, 260), contrast-inverted.
  const int r = 40, side = 2 * r + 3, c = r + 1;
  cv::Mat patch = 255 - g(cv::Rect(500 - c, 260 - c, side, side));
  cv::Mat disc = cv::Mat::zeros(side, side, CV_8U);
  cv::circle(disc, cv::Point(c, c), r, cv::Scalar(255), cv::FILLED);
  const cv::Mat templ = ComputeOrientationField(patch, disc, 1.0, 1.5);
  const FieldCorrelator corr(ref, cv::Size(side, side));
  const cv::Mat score = corr.Correlate(templ, cv::Point2d(c, c), r);
  const std::vector<FieldPeak> peaks = FindFieldPeaks(score, 2, r / 2.0);
  ASSERT_EQ(peaks.size(), 2u);
  EXPECT_EQ(peaks[0].location, cv::Point(500, 260));
  EXPECT_GT(peaks[0].score, 0.7);
  EXPECT_LT(peaks[1].score, 0.6 * peaks[0].score);
}

// FFTW3 and OpenCV's dft compute the same correlation: the score maps agree
// to rounding (templates of several heights, with the placement wrapping at
// the edges), and a whole search finds the same candidates.
TEST(FieldCorrelator, FftwAndOpenCvGiveTheSameScores) {
  const cv::Mat g = Grey(Texture());
  const cv::Mat ref = ComputeOrientationField(g(cv::Rect(0, 0, 517, 433)), cv::Mat(), 1.0, 1.5);
  const cv::Size max_template(101, 101);
  const FieldCorrelator ocv(ref, max_template, FftRoute::kOpenCv);
  const FieldCorrelator estimate(ref, max_template, FftRoute::kFftwEstimate);
  const FieldCorrelator measure(ref, max_template, FftRoute::kFftwMeasure);
  for (const int r : {20, 33, 49}) {
    const int side = 2 * r + 3, c = r + 1;
    cv::Mat patch = 255 - g(cv::Rect(300 - c, 200 - c, side, side));
    cv::Mat disc = cv::Mat::zeros(side, side, CV_8U);
    cv::circle(disc, cv::Point(c, c), r, cv::Scalar(255), cv::FILLED);
    const cv::Mat templ = ComputeOrientationField(patch, disc, 1.0, 1.5);
    const cv::Mat s0 = ocv.Correlate(templ, cv::Point2d(c, c), r);
    double peak = 0;
    cv::Point at;
    cv::minMaxLoc(s0, nullptr, &peak, nullptr, &at);
    EXPECT_EQ(at, cv::Point(300, 200)) << "radius " << r;
    EXPECT_GT(peak, 0.7);
    for (const FieldCorrelator* f : {&estimate, &measure}) {
      const cv::Mat s = f->Correlate(templ, cv::Point2d(c, c), r);
      ASSERT_EQ(s.size(), s0.size());
      EXPECT_LT(cv::norm(s, s0, cv::NORM_INF), 1e-5) << "radius " << r;
    }
  }
  const int q = 300;
  const Sim2 truth = Truth(0.7, 63.0, Eigen::Vector2d(380.0, 300.0), q, q);
  cv::Mat img, mask;
  CutQuery(Texture(), truth, q, q, &img, &mask);
  const MemoryRaster raster(Texture());
  const std::vector<double> scales = {0.56, 0.63, 0.7, 0.78};
  std::vector<double> rotations;
  for (double d = 0; d < 360; d += 10) rotations.push_back(d);
  DenseSearchOptions with_fftw, with_opencv;
  with_fftw.fftw = true;
  with_opencv.fftw = false;
  DenseLevelCache cache(raster);
  const std::vector<DenseCandidate> a =
      DenseSearch(Grey(img), mask, raster, cv::Rect(), scales, rotations, with_fftw, &cache);
  const std::vector<DenseCandidate> b =
      DenseSearch(Grey(img), mask, raster, cv::Rect(), scales, rotations, with_opencv, &cache);
  ASSERT_EQ(a.size(), b.size());
  ASSERT_FALSE(a.empty());
  const Eigen::Vector2d qc((q - 1) / 2.0, (q - 1) / 2.0);
  EXPECT_LT((a[0].satellite_from_query * qc - truth * qc).norm(), 4.0);
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_LT(MaxCornerError(a[i].satellite_from_query, b[i].satellite_from_query, q, q), 1e-6)
        << "candidate " << i;
    EXPECT_NEAR(a[i].score, b[i].score, 1e-5) << "candidate " << i;
  }
}

TEST(AlignFields, RecoversAKnownSimilarityToATenthOfAPixel) {
  const cv::Mat g = Grey(Texture());
  const cv::Mat ref = ComputeOrientationField(g, cv::Mat(), 1.0, 1.5);
  // template(x) = reference(truth * x), cut with bilinear interpolation, toned.
  const int tw = 300, th = 260;
  const Sim2 truth = Truth(1.04, 3.0, Eigen::Vector2d(380.4, 402.7), tw, th);
  cv::Mat q, m;
  CutQuery(Texture(), truth, tw, th, &q, &m);
  cv::Mat tg = 255 - Grey(q);
  const cv::Mat templ = ComputeOrientationField(tg, m, 1.0, 1.5);
  // Start 2.5 px, 2 degrees and 3% away.
  const Sim2 start = Sim2(1.04 * 1.03, truth.angle_rad + RadFromDeg(2.0),
                          truth.translation + Eigen::Vector2d(2.5, -1.5));
  const FieldAlignment a = AlignFields(templ, ref, start, FieldAlignOptions());
  ASSERT_TRUE(a.success);
  EXPECT_LT(MaxCornerError(a.reference_from_template, truth, tw, th), 0.1);
  EXPECT_GT(a.agreement, 0.9);
  EXPECT_GT(a.num_agreeing, 0.8 * a.num_samples);
}

// Features do not match across a contrast inversion with a rotation; the
// dense stage does, to a fraction of a pixel, and says which stage answered.
TEST(DenseStage, RegistersAnInvertedRotatedQuery) {
  const int q = 360;
  const Sim2 truth = Truth(0.62, 137.0, Eigen::Vector2d(402.0, 371.0), q, q);
  cv::Mat img, mask;
  CutQuery(Texture(), truth, q, q, &img, &mask);
  img = cv::Scalar::all(255) - img;
  const MemoryRaster raster(Texture());
  RegisterOptions features_only;
  features_only.dense_search = false;
  const RegistrationReport f =
      Register(ImageU8FromMat(img), ImageU8FromMat(mask), raster, {}, features_only);
  EXPECT_EQ(f.status, "rejected")
      << "features matched an inverted query: the test no longer tests the dense stage";
  const RegistrationReport r = Register(ImageU8FromMat(img), ImageU8FromMat(mask), raster, {}, {});
  ASSERT_TRUE(r.ok()) << r.reason;
  EXPECT_EQ(r.method, "dense");
  EXPECT_LT(MaxCornerError(r.satellite_from_query, truth, q, q), 0.5)
      << "centre " << (r.center_px - Eigen::Vector2d(402, 371)).transpose() << " rotation "
      << r.rotation_deg << " scale " << r.scale;
  {
    const DenseRefinement d =
        RefineDense(Grey(img), mask, raster, truth, 512, 1.5, FieldAlignOptions());
    EXPECT_LT(MaxCornerError(d.satellite_from_query, truth, q, q), 0.5) << "from the truth";
  }
  EXPECT_GT(r.confidence_terms.at("dense_significance"),
            1.5 * RegisterOptions().min_dense_significance);
  EXPECT_LT(r.second_best_ratio, 0.7);
  // The dense answer's error bars: valid, and the answer (within half a
  // pixel) not many sigma off, nor the sigma absurdly wide.
  ASSERT_TRUE(r.uncertainty.valid);
  EXPECT_EQ(r.uncertainty.method, "ceres_covariance_field_alignment");
  EXPECT_GT(r.uncertainty.center_sigma_px, 0.0);
  EXPECT_LT(r.uncertainty.center_sigma_px, 1.0);
  EXPECT_LT(r.uncertainty.rotation_sigma_deg, 1.0);
  EXPECT_LT(r.log10_nfa, RegisterOptions().max_log10_nfa);
  bool listed = false;
  for (const RegistrationHypothesis& h : r.hypotheses) listed |= h.stage == "dense";
  EXPECT_TRUE(listed);
}

TEST(DenseStage, AQueryFromElsewhereIsRejectedByBothStages) {
  cv::Mat img, mask;
  const int q = 360;
  CutQuery(ProceduralTexture(768, 768, 99), Truth(0.62, 40, Eigen::Vector2d(384, 384), q, q), q, q,
           &img, &mask);
  const MemoryRaster raster(Texture());
  const RegistrationReport r = Register(ImageU8FromMat(img), ImageU8FromMat(mask), raster, {}, {});
  EXPECT_EQ(r.status, "rejected") << "method " << r.method << " at " << r.center_px.transpose();
  EXPECT_NE(r.reason.find("dense stage"), std::string::npos) << r.reason;
}

// The coarse-to-fine search (every other rotation and scale at half the
// resolution, then the full grid around its candidates) finds the pose the
// exhaustive search finds, on a contrast-inverted query with known truth; and
// a query from elsewhere is refused with either search.
TEST(DenseSearch, CoarseToFineFindsWhatTheExhaustiveSearchFinds) {
  const int q = 360;
  const Sim2 truth = Truth(0.62, 137.0, Eigen::Vector2d(402.0, 371.0), q, q);
  cv::Mat img, mask;
  CutQuery(Texture(), truth, q, q, &img, &mask);
  const cv::Mat grey = 255 - Grey(img);
  const MemoryRaster raster(Texture());
  std::vector<double> scales, rotations;
  for (double s = 0.4; s <= 1.0; s *= DenseSearchOptions().scale_step) scales.push_back(s);
  for (double r = 0; r < 360; r += DenseSearchOptions().rotation_step_deg) rotations.push_back(r);
  DenseSearchOptions exhaustive, coarse_to_fine;
  exhaustive.coarse_to_fine = false;
  coarse_to_fine.coarse_to_fine = true;
  coarse_to_fine.coarse_min_footprint = 0;  // every scale through the coarse pass
  DenseLevelCache cache(raster);
  const std::vector<DenseCandidate> e =
      DenseSearch(grey, mask, raster, cv::Rect(), scales, rotations, exhaustive, &cache);
  const std::vector<DenseCandidate> c =
      DenseSearch(grey, mask, raster, cv::Rect(), scales, rotations, coarse_to_fine, &cache);
  ASSERT_FALSE(e.empty());
  ASSERT_FALSE(c.empty());
  const Eigen::Vector2d qc((q - 1) / 2.0, (q - 1) / 2.0);
  EXPECT_LT((e[0].satellite_from_query * qc - truth * qc).norm(), 4.0)
      << "the exhaustive search misses the truth: the test compares nothing";
  // The same hypothesis, the same peak: the fine level computes it as the exhaustive search does.
  EXPECT_EQ(c[0].rotation_deg, e[0].rotation_deg);
  EXPECT_EQ(c[0].scale, e[0].scale);
  EXPECT_LT(MaxCornerError(c[0].satellite_from_query, e[0].satellite_from_query, q, q), 1e-6);
  EXPECT_NEAR(c[0].significance, e[0].significance, 1e-6);
  const DenseRefinement re =
      RefineDenseCoarseToFine(grey, mask, raster, e[0].satellite_from_query, FieldAlignOptions());
  const DenseRefinement rc =
      RefineDenseCoarseToFine(grey, mask, raster, c[0].satellite_from_query, FieldAlignOptions());
  ASSERT_TRUE(re.success && rc.success);
  EXPECT_LT(MaxCornerError(rc.satellite_from_query, truth, q, q), 0.5);
  EXPECT_LT(MaxCornerError(rc.satellite_from_query, re.satellite_from_query, q, q), 0.05);

  // An impostor (a texture the raster does not contain), the dense stage
  // forced (no feature answer can pass): refused by both searches. The scale
  // known to 20% (4 scale hypotheses, the whole rotation sweep) keeps it quick.
  RegistrationHints hints;
  hints.scale = 0.62;
  cv::Mat other, other_mask;
  CutQuery(ProceduralTexture(768, 768, 99), Truth(0.62, 40, Eigen::Vector2d(384, 384), q, q), q, q,
           &other, &other_mask);
  for (const bool c2f : {false, true}) {
    RegisterOptions o;
    o.min_inliers = o.clear_verified_inliers = o.trusted_feature_inliers = 1000000;
    o.dense.coarse_to_fine = c2f;
    o.dense.coarse_min_footprint = 0;
    const RegistrationReport r =
        Register(ImageU8FromMat(other), ImageU8FromMat(other_mask), raster, hints, o);
    EXPECT_EQ(r.status, "rejected")
        << (c2f ? "coarse to fine" : "exhaustive") << ": accepted at " << r.center_px.transpose();
    EXPECT_NE(r.reason.find("dense stage"), std::string::npos) << r.reason;
  }
}

// Small footprints are searched exhaustively under coarse to fine: NAIP 2014 queries of 512 px at
// 0.35 and 0.33 satellite px per query px (footprints of 180 and 171 satellite px, 2.8 and 2.7 x
// template_px; the cases 0 and 6 of bench_dense --seed 1) against the 2020 raster, over the
// registration's whole grid: the truth among the candidates (first for the
// first query), where the coarse pass applied to every scale loses it.
TEST(DenseSearch, CoarseToFineKeepsSmallFootprints) {
  const std::string dir = std::string(GEOALIGN_SHARED_DATA_DIR) + "/naip_minnesota/";
  if (!std::filesystem::exists(dir + "naip_20140720.tif"))
    GTEST_SKIP() << "no shared data at " << dir;
  const cv::Mat y2014 = cv::imread(dir + "naip_20140720.tif", cv::IMREAD_COLOR);
  const cv::Mat y2020 = cv::imread(dir + "naip_20200831.tif", cv::IMREAD_COLOR);
  ASSERT_FALSE(y2014.empty() || y2020.empty());
  const MemoryRaster sat(y2020);
  const int q = 512;
  const RegisterOptions ro;
  std::vector<double> scales, rotations;
  for (double v = SearchMinScale(ro, q); v <= ro.max_scale * 1.0001; v *= ro.dense.scale_step)
    if (v * q <= ro.max_footprint_over_raster * std::max(y2020.cols, y2020.rows))
      scales.push_back(v);
  for (double d = 0; d < 360 - 1e-9; d += ro.dense.rotation_step_deg) rotations.push_back(d);
  DenseSearchOptions c2f = ro.dense;
  c2f.coarse_to_fine = true;
  const Eigen::Vector2d qc((q - 1) / 2.0, (q - 1) / 2.0);
  // The first candidate near the truth (centre within 12 level px, rotation
  // and scale within one step), or -1.
  auto rank = [&](const std::vector<DenseCandidate>& found, const Sim2& truth) {
    for (size_t i = 0; i < found.size(); ++i) {
      const DenseCandidate& c = found[i];
      const double dr =
          std::abs(WrapDegrees180(DegFromRad(c.satellite_from_query.angle_rad - truth.angle_rad)));
      if ((c.satellite_from_query * qc - truth * qc).norm() <= 12.0 * (1 << c.level) &&
          dr <= ro.dense.rotation_step_deg &&
          std::abs(std::log(c.scale / truth.scale)) <= std::log(ro.dense.scale_step))
        return static_cast<int>(i);
    }
    return -1;
  };
  struct Case {
    double scale, rotation_deg;
    Eigen::Vector2d centre;
  };
  const Case cases[] = {{0.35231, 48.1956, {272.54, 351.99}},
                        {0.33488, 115.8333, {292.06, 287.27}}};
  for (const Case& k : cases) {
    const Sim2 truth = Truth(k.scale, k.rotation_deg, k.centre, q, q);
    cv::Mat img, mask;
    CutQuery(y2014, truth, q, q, &img, &mask);
    DenseLevelCache cache(sat);
    const std::vector<DenseCandidate> found =
        DenseSearch(Grey(img), mask, sat, cv::Rect(), scales, rotations, c2f, &cache);
    const int r = rank(found, truth);
    EXPECT_GE(r, 0) << "scale " << k.scale << ": the truth is not among the candidates";
    if (&k != &cases[0]) continue;
    EXPECT_EQ(r, 0);
    DenseSearchOptions all_coarse = c2f;
    all_coarse.coarse_min_footprint = 0;
    EXPECT_EQ(
        rank(DenseSearch(Grey(img), mask, sat, cv::Rect(), scales, rotations, all_coarse, &cache),
             truth),
        -1)
        << "the coarse pass finds this footprint: the test no longer tests the guard";
  }
}

// A footprint of ~110 satellite pixels in a 1536 px raster: the megapixel
// cap's level (4x down) leaves its disc at 27 px, under half the template,
// so it is searched one level finer (it was skipped: small flights over
// coarse imagery were never found by the dense stage).
TEST(DenseSearch, AFootprintTooSmallForTheCapsLevelIsSearchedOneLevelFiner) {
  const cv::Mat texture = ProceduralTexture(1536, 1536, 23);
  const MemoryRaster sat(texture);
  const int q = 1024;
  const double scale = 0.107;
  const Sim2 truth = Truth(scale, 137.0, {901.3, 644.8}, q, q);
  cv::Mat img, mask;
  CutQuery(texture, truth, q, q, &img, &mask);
  const DenseSearchOptions o;
  ASSERT_GT(1536.0 * 1536.0 / 16, o.max_megapixels * 1e6 / 4) << "the cap no longer forces 4x down";
  ASSERT_LT(scale * q / 4, 0.5 * o.template_px) << "the footprint fits the cap's level";
  const std::vector<double> scales = {scale / o.scale_step, scale, scale * o.scale_step};
  std::vector<double> rotations;
  for (double d = 0; d < 360 - 1e-9; d += o.rotation_step_deg) rotations.push_back(d);
  DenseLevelCache cache(sat);
  const std::vector<DenseCandidate> found =
      DenseSearch(Grey(img), mask, sat, cv::Rect(), scales, rotations, o, &cache);
  ASSERT_FALSE(found.empty()) << "no scale was searched";
  const Eigen::Vector2d qc((q - 1) / 2.0, (q - 1) / 2.0);
  const DenseCandidate& best = found[0];
  EXPECT_EQ(best.level, 1);
  EXPECT_LT((best.satellite_from_query * qc - truth * qc).norm(), 4.0);
  EXPECT_LT(
      std::abs(WrapDegrees180(DegFromRad(best.satellite_from_query.angle_rad - truth.angle_rad))),
      o.rotation_step_deg);
  EXPECT_LT(std::abs(std::log(best.scale / scale)), std::log(o.scale_step));
}

// Real cross-source pairs: NAIP 2009 NIR and 2020 RGB against 2014 RGB.
TEST(DenseStage, NaipAcrossYearsAndBands) {
  const std::string dir = std::string(GEOALIGN_SHARED_DATA_DIR) + "/naip_minnesota/";
  if (!std::filesystem::exists(dir + "naip_20140720.tif"))
    GTEST_SKIP() << "no shared data at " << dir;
  // 5 m grids in EPSG:26914 with origins (485900, 5209247) for 2009 and
  // (485900, 5209245) for 2014 (gdalinfo): 2014 pixel = 2009 pixel - (0, 0.4).
  const cv::Mat sat = cv::imread(dir + "naip_20140720.tif", cv::IMREAD_COLOR);
  const cv::Mat y2009 = cv::imread(dir + "naip_20090818.tif", cv::IMREAD_UNCHANGED);
  ASSERT_FALSE(sat.empty());
  ASSERT_EQ(y2009.channels(), 4);
  cv::Mat nir;
  cv::extractChannel(y2009, nir, 3);
  cv::cvtColor(nir, nir, cv::COLOR_GRAY2BGR);
  const MemoryRaster raster(sat);
  const int q = 512;
  const Sim2 truth = Truth(0.45, 212.0, Eigen::Vector2d(470, 350), q, q);
  cv::Mat img, mask;
  CutQuery(nir, truth, q, q, &img, &mask);
  const Sim2 truth_2014 = Sim2(1.0, 0.0, Eigen::Vector2d(0, -0.4)) * truth;
  const RegistrationReport r = Register(ImageU8FromMat(img), ImageU8FromMat(mask), raster, {}, {});
  ASSERT_TRUE(r.ok()) << r.reason;
  const Eigen::Vector2d qc((q - 1) / 2.0, (q - 1) / 2.0);
  EXPECT_LT((r.satellite_from_query * qc - truth_2014 * qc).norm(), 3.0);
  EXPECT_NEAR(r.rotation_deg, 212.0, 2.0);
  EXPECT_NEAR(r.scale / truth.scale, 1.0, 0.03);
}

TEST(WithoutDarkest, LeavesOutTheDarkestShareOfTheValidPixels) {
  // A horizontal ramp 0..255: the darkest quarter is the left quarter.
  cv::Mat ramp(200, 256, CV_8U);
  for (int y = 0; y < ramp.rows; ++y)
    for (int x = 0; x < ramp.cols; ++x) ramp.at<uint8_t>(y, x) = static_cast<uint8_t>(x);
  const cv::Mat lit = WithoutDarkest(ramp, cv::Mat(), 0.25);
  EXPECT_NEAR(cv::countNonZero(lit) / double(ramp.total()), 0.75, 0.02);
  EXPECT_EQ(lit.at<uint8_t>(100, 10), 0);
  EXPECT_EQ(lit.at<uint8_t>(100, 200), 255);
  // The share is of the valid pixels; invalid ones stay out.
  cv::Mat mask(ramp.size(), CV_8U, cv::Scalar(255));
  mask(cv::Rect(128, 0, 128, 200)).setTo(0);  // only 0..127 valid
  const cv::Mat lit_half = WithoutDarkest(ramp, mask, 0.25);
  EXPECT_NEAR(cv::countNonZero(lit_half) / (128.0 * 200), 0.75, 0.03);
  EXPECT_EQ(cv::countNonZero(lit_half(cv::Rect(128, 0, 128, 200))), 0);
  EXPECT_EQ(lit_half.at<uint8_t>(100, 20), 0);
  // Nothing left out at 0: the mask itself.
  EXPECT_EQ(cv::countNonZero(WithoutDarkest(ramp, mask, 0.0) != mask), 0);
}

// A query whose shadows fell elsewhere (another sun), as the benchmark's
// "shadows" tier makes it: the shadows at their place brightened, a copy
// moved by 12 query px darkened. The orientation fields of the whole query
// follow the moved copy; without its darkest quarter the fit is on the
// crowns and the lit ground, where the satellite is.
TEST(DenseStage, TheFieldFitLeavesOutShadowsOfAnotherSun) {
  const cv::Mat sat = SharedColoradoCrop();
  if (sat.empty()) GTEST_SKIP() << "no shared data at " << SharedColoradoPath();
  const int q = 512;
  const Sim2 truth = Truth(0.8, 63.0, Eigen::Vector2d(610, 570), q, q);
  cv::Mat img, mask;
  CutQuery(sat, truth, q, q, &img, &mask);
  testing::MoveShadows(&img, Eigen::Vector2d(12 * 0.8, 12 * 0.6));
  const MemoryRaster raster(sat);
  const cv::Mat g = Grey(img);
  const DenseRefinement whole =
      RefineDenseCoarseToFine(g, mask, raster, truth, FieldAlignOptions());
  const DenseRefinement lit =
      RefineDenseCoarseToFine(g, WithoutDarkest(g, mask, 0.25), raster, truth, FieldAlignOptions());
  ASSERT_TRUE(whole.success && lit.success);
  const double whole_err = MaxCornerError(whole.satellite_from_query, truth, q, q);
  const double lit_err = MaxCornerError(lit.satellite_from_query, truth, q, q);
  EXPECT_GT(whole_err, 2.0)
      << "the moved shadows no longer pull the whole query's fit: the test tests nothing";
  EXPECT_LT(lit_err, 1.0) << "whole query " << whole_err;
  EXPECT_GT(lit.significance, RegisterOptions().min_dense_significance);
}

// The dense stage on queries with moved shadows (the features refused by a
// gate out of their reach). At 200 degrees the fields find the truth; at 63
// degrees the whole query's fit holds the shadows' pose, 10 px off, and the
// fit without the dark quarter (at the truth) must not let that be accepted.
TEST(DenseStage, ShadowsOfAnotherSunDoNotPassAsAnAnswer) {
  const cv::Mat sat = SharedColoradoCrop();
  if (sat.empty()) GTEST_SKIP() << "no shared data at " << SharedColoradoPath();
  const MemoryRaster raster(sat);
  RegisterOptions dense_only;
  dense_only.min_inliers = dense_only.clear_verified_inliers = dense_only.trusted_feature_inliers =
      1000000;
  dense_only.fields_dark_fraction = 0.25;
  const int q = 512;
  for (const double rotation : {200.0, 63.0}) {
    const Sim2 truth = Truth(0.8, rotation, Eigen::Vector2d(610, 570), q, q);
    cv::Mat img, mask;
    CutQuery(sat, truth, q, q, &img, &mask);
    testing::MoveShadows(&img, Eigen::Vector2d(12 * 0.8, 12 * 0.6));
    const RegistrationReport r =
        Register(ImageU8FromMat(img), ImageU8FromMat(mask), raster, {}, dense_only);
    const double err = MaxCornerError(r.satellite_from_query, truth, q, q);
    if (rotation == 200.0) {
      ASSERT_TRUE(r.ok()) << r.reason;
      EXPECT_EQ(r.method, "dense");
      EXPECT_LT(err, 0.5);
    } else {
      EXPECT_TRUE(!r.ok() || err < 1.5) << "accepted " << err << " px off";
      if (!r.ok()) {
        EXPECT_NE(r.reason.find("darkest"), std::string::npos) << r.reason;
      }
    }
  }
}

TEST(DenseStage, OptionsAreValidated) {
  DenseSearchOptions o;
  std::string e;
  EXPECT_TRUE(o.IsValid(&e)) << e;
  o.scale_step = 1.0;
  EXPECT_FALSE(o.IsValid(&e));
  EXPECT_NE(e.find("scale_step"), std::string::npos);
  o = DenseSearchOptions();
  o.coarse_min_footprint = -1;
  EXPECT_FALSE(o.IsValid(&e));
  EXPECT_NE(e.find("coarse_min_footprint"), std::string::npos);
  RegisterOptions ro;
  ro.dense.rotation_step_deg = 0;
  EXPECT_FALSE(ro.IsValid(&e));
  ro = RegisterOptions();
  ro.max_dense_second_ratio = 1.0;
  EXPECT_FALSE(ro.IsValid(&e));
  ro = RegisterOptions();
  ro.min_dense_agreement = 1.0;
  EXPECT_FALSE(ro.IsValid(&e));
  EXPECT_NE(e.find("min_dense_agreement"), std::string::npos);
  ro = RegisterOptions();
  ro.fields_dark_fraction = 0.95;
  EXPECT_FALSE(ro.IsValid(&e));
  EXPECT_NE(e.find("fields_dark_fraction"), std::string::npos);
}

}  // namespace
}  // namespace geoalign
