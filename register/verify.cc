// The verification of Registrar (registrar.h): one hypothesis at full detail,
// by guided matching inside a small window around each point's predicted
// landing point on a satellite crop, with the query warped onto the crop.

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "register/gate.h"
#include "register/image_util.h"
#include "register/registrar.h"

namespace geoalign::internal {

namespace {

// The warped query needs this many valid crop pixels.
constexpr int kMinWarpedPixels = 400;
// Guided matching and fitting: this many passes, the window shrinking after
// the first (whose inlier threshold is kFirstPassThresholdFactor x wider).
constexpr int kGuidedPasses = 3;
constexpr double kFirstPassThresholdFactor = 1.5;
// Seed offsets of the verification's RANSACs (the passes; the second place).
constexpr uint64_t kPassSeedOffset = 7;
constexpr uint64_t kSecondPlaceSeedOffset = 99;

cv::Mat ToCvMatAffine(const Sim2& s) {
  const Eigen::Matrix<double, 2, 3> m = s.ToMatrix2x3();
  cv::Mat out(2, 3, CV_64F);
  for (int r = 0; r < 2; ++r)
    for (int c = 0; c < 3; ++c) out.at<double>(r, c) = m(r, c);
  return out;
}

// The query warped onto a crop (crop <- query), pre-shrunk so that the warp
// does not alias; grey (normalised) and validity mask within the crop's.
class QueryWarper {
 public:
  QueryWarper(const cv::Mat& query_bgr, const cv::Mat& query_mask, double g, const cv::Size& size,
              const cv::Mat& sat_valid, const RegisterOptions& o)
      : size_(size), sat_valid_(sat_valid), o_(o) {
    qsmall_bgr_ = g < 0.95 ? ResizeArea(query_bgr, g) : query_bgr;
    if (!query_mask.empty()) {
      qsmall_mask_ = g < 0.95 ? ResizeArea(query_mask, g, cv::INTER_NEAREST) : query_mask;
    }
    const Sim2 qsmall_from_query = g < 0.95 ? ResizedFromFull(g) : Sim2();
    query_from_qsmall_ = qsmall_from_query.Inverse();
  }

  void Warp(const Sim2& crop_from_query, cv::Mat* grey, cv::Mat* mask) const {
    const Sim2 c_from_small = crop_from_query * query_from_qsmall_;
    cv::Mat M = ToCvMatAffine(c_from_small);
    cv::Mat warped, wmask;
    cv::warpAffine(qsmall_bgr_, warped, M, size_, cv::INTER_LINEAR, cv::BORDER_CONSTANT);
    cv::Mat src_mask =
        qsmall_mask_.empty() ? cv::Mat(qsmall_bgr_.size(), CV_8U, cv::Scalar(255)) : qsmall_mask_;
    cv::warpAffine(src_mask, wmask, M, size_, cv::INTER_NEAREST, cv::BORDER_CONSTANT,
                   cv::Scalar(0));
    wmask = ErodeMask(wmask, 2);
    cv::bitwise_and(wmask, sat_valid_, wmask);
    *mask = wmask;
    *grey = NormalizeForMatching(warped, wmask, o_.clahe_clip_limit, o_.clahe_tile_px);
  }

 private:
  cv::Mat qsmall_bgr_, qsmall_mask_;
  Sim2 query_from_qsmall_;
  cv::Size size_;
  cv::Mat sat_valid_;
  const RegisterOptions& o_;
};

// Dense agreement of a warp (crop <- query) with the crop, at most
// dense_score_max_px on the crop's longer side.
class DenseScorer {
 public:
  DenseScorer(const QueryWarper& warper, const cv::Mat& sat_grey, int max_px) : warper_(warper) {
    kd_ = std::min(1.0, static_cast<double>(max_px) / std::max(sat_grey.cols, sat_grey.rows));
    sat_small_ = kd_ < 1 ? ResizeArea(sat_grey, kd_) : sat_grey;
  }
  double operator()(const Sim2& crop_from_query) const {
    cv::Mat g, m;
    warper_.Warp(crop_from_query, &g, &m);
    if (kd_ < 1) {
      g = ResizeArea(g, kd_);
      m = ResizeArea(m, kd_, cv::INTER_NEAREST);
    }
    return GradientAgreement(g, sat_small_, m, 1.0);
  }

 private:
  const QueryWarper& warper_;
  double kd_ = 1;
  cv::Mat sat_small_;
};

}  // namespace

// Step 1: the satellite crop around the footprint (margin: the search radius
// and a share of the footprint), at the query's detail.
bool Registrar::ReadVerifyCrop(const Sim2& satellite_from_query, double radius_sat_px,
                               VerifyCrop* out) const {
  const double s = satellite_from_query.scale;
  const cv::Rect2d fp = FootprintBounds(satellite_from_query, query_bgr_.cols, query_bgr_.rows);
  const double x0 = fp.x, y0 = fp.y, x1 = fp.x + fp.width, y1 = fp.y + fp.height;
  const double margin =
      o_.verify_margin_fraction * std::max(x1 - x0, y1 - y0) + radius_sat_px + o_.verify_margin_px;
  const cv::Rect crop_full = cv::Rect(cv::Point(static_cast<int>(std::floor(x0 - margin)),
                                                static_cast<int>(std::floor(y0 - margin))),
                                      cv::Point(static_cast<int>(std::ceil(x1 + margin)),
                                                static_cast<int>(std::ceil(y1 + margin)))) &
                             cv::Rect(0, 0, sat_.Width(), sat_.Height());
  if (crop_full.width < 16 || crop_full.height < 16) return false;
  // Crop pixels per satellite pixel: the query's detail where it is coarser;
  // a small footprint is upsampled (up to 4x) so that both sides yield enough
  // keypoints; at most fine_max_px on the longer side.
  const double footprint = std::max(x1 - x0, y1 - y0);
  double f = std::max({s, std::min(1.0, footprint / 400.0), 0.25,
                       std::max(crop_full.width, crop_full.height) / double(o_.fine_max_px)});
  if (f >= 1.0) {
    const int out_w = std::max(1, static_cast<int>(std::lround(crop_full.width / f)));
    const int out_h = std::max(1, static_cast<int>(std::lround(crop_full.height / f)));
    f = crop_full.width / double(out_w);  // exact for x; y within a fraction of a pixel
    const RasterWindow win =
        sat_.Read(crop_full.x, crop_full.y, crop_full.width, crop_full.height, out_w, out_h);
    out->crop = MatFromImageU8(win.image);
    out->crop_mask = win.mask.empty() ? cv::Mat() : MatFromImageU8(win.mask);
  } else {
    const RasterWindow win = sat_.Read(crop_full.x, crop_full.y, crop_full.width, crop_full.height,
                                       crop_full.width, crop_full.height);
    out->crop = ResizeArea(MatFromImageU8(win.image), 1.0 / f, cv::INTER_CUBIC);
    if (!win.mask.empty())
      out->crop_mask = ResizeArea(MatFromImageU8(win.mask), 1.0 / f, cv::INTER_NEAREST);
  }
  if (out->crop.empty()) return false;
  out->factor = f;
  out->full_from_crop = FullFromLevel(f, Eigen::Vector2d(crop_full.x, crop_full.y));
  return true;
}

// Step 3, pass 0: a second place among the guided matches that are not
// inliers (another place inside the window, not a sliver of the same one).
void Registrar::FindSecondPlace(const Eigen::Vector2d& centre_crop, double r0, GuidedFit* g) const {
  std::vector<Eigen::Vector2d> s2, d2;
  for (size_t k = 0; k < g->src.size(); ++k) {
    if (g->fit.inlier_mask[k]) continue;
    s2.push_back(g->src[k]);
    d2.push_back(g->dst[k]);
  }
  if (s2.size() < static_cast<size_t>(o_.min_verify_matches)) return;
  const SimilarityFit f2 = FitSimilarityRansac(s2, d2, o_.fine_threshold_px, o_.ransac_max_trials,
                                               o_.seed + kSecondPlaceSeedOffset);
  if (!f2.success) return;
  const Eigen::Vector2d& c = centre_crop;
  if ((f2.target_from_source * c - g->fit.target_from_source * c).norm() >
      std::max(4 * o_.fine_threshold_px, 0.5 * r0)) {
    g->second_correction = f2.target_from_source;
    g->second_inliers = f2.num_inliers;
  }
}

// Step 3: guided matching, then fitting; the window shrinking after the
// first pass. False when too few matches or no fit.
bool Registrar::GuidedMatchAndFit(const FeatureSet& wq_features, const FeatureSet& sat_features,
                                  const Eigen::Vector2d& centre_crop, double r0,
                                  double angular_tolerance_rad, GuidedFit* g) const {
  for (int pass = 0; pass < kGuidedPasses; ++pass) {
    std::vector<Eigen::Vector2d> predicted(wq_features.size());
    std::vector<double> radius(wq_features.size());
    for (size_t i = 0; i < wq_features.size(); ++i) {
      const Eigen::Vector2d p(wq_features.keypoints[i].pt.x, wq_features.keypoints[i].pt.y);
      predicted[i] = g->correction * p;
      if (pass == 0) {
        radius[i] = r0 + angular_tolerance_rad * (p - centre_crop).norm();
      } else {
        radius[i] = std::max(3.0, 2.5 * o_.fine_threshold_px);
      }
    }
    g->matches = GuidedMatch(wq_features, predicted, radius, sat_features, o_.matching);
    g->src.clear();
    g->dst.clear();
    for (const Match& m : g->matches) {
      g->src.emplace_back(wq_features.keypoints[m.query].pt.x, wq_features.keypoints[m.query].pt.y);
      g->dst.emplace_back(sat_features.keypoints[m.satellite].pt.x,
                          sat_features.keypoints[m.satellite].pt.y);
    }
    if (g->src.size() < static_cast<size_t>(o_.min_verify_matches)) return false;
    SimilarityFit trial = FitSimilarityRansac(
        g->src, g->dst, o_.fine_threshold_px * (pass == 0 ? kFirstPassThresholdFactor : 1.0),
        o_.ransac_max_trials, o_.seed + kPassSeedOffset + pass);
    if (!trial.success) return false;
    if (o_.ceres_refine)
      RefineSimilarityCeres(g->src, g->dst, o_.huber_px, o_.fine_threshold_px, &trial);
    g->fit = trial;
    if (pass == 0) FindSecondPlace(centre_crop, r0, g);
    g->correction = g->fit.target_from_source;
  }
  return true;
}

FineResult Registrar::Verify(const Sim2& satellite_from_query, double radius_sat_px,
                             double angular_tolerance_rad) {
  FineResult r;
  const Stopwatch t0;
  // 1. The satellite crop.
  VerifyCrop vc;
  if (!ReadVerifyCrop(satellite_from_query, radius_sat_px, &vc)) return r;
  const Sim2 crop_from_query_initial = vc.full_from_crop.Inverse() * satellite_from_query;
  // 2. Features of the crop and of the query warped onto it.
  const cv::Mat sat_valid =
      vc.crop_mask.empty() ? cv::Mat(vc.crop.size(), CV_8U, cv::Scalar(255)) : vc.crop_mask.clone();
  const QueryWarper warper(query_bgr_, query_mask_, std::min(1.0, crop_from_query_initial.scale),
                           vc.crop.size(), sat_valid, o_);
  const cv::Mat sat_grey =
      NormalizeForMatching(vc.crop, vc.crop_mask, o_.clahe_clip_limit, o_.clahe_tile_px);
  cv::Mat wq_grey, wq_mask;
  warper.Warp(crop_from_query_initial, &wq_grey, &wq_mask);
  if (cv::countNonZero(wq_mask) < kMinWarpedPixels) return r;
  // The two images are at most fine_max_px a side. Over 1.5 x verify_tile_px
  // they are detected in tiles, both cores on one image: a 1024 px crop's two
  // detections took 0.46-0.50 s in 512 px tiles against 0.64-0.78 s whole
  // (OpenCV builds each Gaussian pyramid on one core), 0.2% fewer inliers.
  // One after the other: side by side, whole, they took the same time and
  // twice the memory (two pyramids of a doubled 1024 px image at once: 620 MB
  // peak against 377 MB), most of it fresh pages the kernel zeroes.
  FeatureOptions detect = o_.features;
  if (std::max(vc.crop.cols, vc.crop.rows) > 1.5 * o_.verify_tile_px)
    detect.tile_px = o_.verify_tile_px;
  const FeatureSet sat_features = DetectFeatures(sat_grey, ErodeMask(sat_valid, 2), detect);
  const FeatureSet wq_features = DetectFeatures(wq_grey, wq_mask, detect);
  timings_["verify_features"] += t0.Seconds();
  const size_t min_features = static_cast<size_t>(o_.min_verify_matches);
  if (wq_features.size() < min_features || sat_features.size() < min_features) return r;
  // 3. Guided matching and fitting (crop <- warped query).
  const Stopwatch t1;
  const Eigen::Vector2d centre_crop = crop_from_query_initial * query_center_;
  const double r0 = radius_sat_px / vc.factor;
  GuidedFit g;
  if (!GuidedMatchAndFit(wq_features, sat_features, centre_crop, r0, angular_tolerance_rad, &g))
    return r;
  timings_["verify_match_fit"] += t1.Seconds();
  const Sim2 crop_from_query = g.correction * crop_from_query_initial;
  r.rms_crop_px = g.fit.rms_px;
  // 4. Dense agreement of the answer, and of the in-window second place.
  {
    const DenseScorer dense_of(warper, sat_grey, o_.dense_score_max_px);
    const Stopwatch t3;
    r.dense_score = dense_of(crop_from_query);
    if (g.second_correction) {
      // The second place's warp: its correction applied to the initial warp.
      const double d2 = dense_of(*g.second_correction * crop_from_query_initial);
      r.second_place_ratio =
          HypothesisScore(g.second_inliers, d2, o_.dense_floor) /
          std::max(1e-9, HypothesisScore(g.fit.num_inliers, r.dense_score, o_.dense_floor));
    }
    timings_["dense_score"] += t3.Seconds();
  }
  // 5. The answer, and the correspondences in full-resolution frames.
  r.satellite_from_query = vc.full_from_crop * crop_from_query;
  r.num_matches = static_cast<int>(g.matches.size());
  r.num_inliers = g.fit.num_inliers;
  r.rms_sat_px = g.fit.rms_px * vc.factor;
  const Sim2 query_from_crop_wq = crop_from_query_initial.Inverse();  // query <- warped-query crop
  for (size_t k = 0; k < g.src.size(); ++k) {
    if (!g.fit.inlier_mask[k]) continue;
    r.inliers.push_back({query_from_crop_wq * g.src[k], vc.full_from_crop * g.dst[k]});
  }
  // A-contrario: each guided match of an unrelated image lands anywhere in
  // its first-pass window (radius at least r0), so within the inlier radius of
  // the prediction with probability (threshold / r0)^2; 2 matches fix a similarity.
  const double eps = o_.fine_threshold_px;
  r.log10_nfa_local = Log10Nfa(r.num_matches, r.num_inliers, 2,
                               2 * std::log10(std::min(1.0, eps / std::max(eps, r0))), 0.0);
  r.success = true;
  return r;
}

}  // namespace geoalign::internal
