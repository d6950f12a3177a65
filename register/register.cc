#include "register/register.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include <opencv2/imgproc.hpp>

#include "core/cancel.h"
#include "core/error.h"
#include "core/log.h"
#include "register/gate.h"
#include "register/image_util.h"
#include "register/registrar.h"

namespace geoalign {

namespace internal {

namespace {

double ConvexHullArea(const std::vector<Eigen::Vector2d>& pts) {
  if (pts.size() < 3) return 0;
  std::vector<cv::Point2f> p, hull;
  for (const auto& v : pts) p.emplace_back(static_cast<float>(v.x()), static_cast<float>(v.y()));
  cv::convexHull(p, hull);
  return hull.size() >= 3 ? cv::contourArea(hull) : 0.0;
}

// Two answers are the same when their rotations differ by at most this
// (degrees) and their scales by less than this factor (and their centres lie
// within the caller's tolerance).
constexpr double kSameAnswerRotationDeg = 12;
constexpr double kSameAnswerScaleRatio = 1.25;

}  // namespace

double RotationDegOf(const Sim2& s) { return WrapDegrees360(-DegFromRad(s.angle_rad)); }

bool SameAnswer(const Sim2& a, const Sim2& b, const Eigen::Vector2d& query_center, double tol_px) {
  if ((a * query_center - b * query_center).norm() > tol_px) return false;
  if (std::abs(WrapDegrees180(DegFromRad(a.angle_rad - b.angle_rad))) > kSameAnswerRotationDeg)
    return false;
  const double r = a.scale / b.scale;
  return r < kSameAnswerScaleRatio && r > 0.8;  // 0.8 = 1 / kSameAnswerScaleRatio
}

double LargestMove(const Sim2& a, const Sim2& b, int qw, int qh) {
  double d = 0;
  for (const Eigen::Vector2d& q :
       {Eigen::Vector2d((qw - 1) / 2.0, (qh - 1) / 2.0), Eigen::Vector2d(0, 0),
        Eigen::Vector2d(qw - 1, 0), Eigen::Vector2d(0, qh - 1), Eigen::Vector2d(qw - 1, qh - 1)}) {
    d = std::max(d, (a * q - b * q).norm());
  }
  return d;
}

cv::Rect WindowAround(const Eigen::Vector2d& c, double reach, int w, int h) {
  return cv::Rect(cv::Point(static_cast<int>(std::floor(c.x() - reach)),
                            static_cast<int>(std::floor(c.y() - reach))),
                  cv::Point(static_cast<int>(std::ceil(c.x() + reach)),
                            static_cast<int>(std::ceil(c.y() + reach)))) &
         cv::Rect(0, 0, w, h);
}

Registrar::Registrar(const ImageU8& query, const ImageU8& query_mask, SatelliteIndex* index,
                     const RegistrationHints& hints, const RegisterOptions& options,
                     const ProgressCallback& progress)
    : levels_(index->levels()),
      sat_(index->raster()),
      hints_(hints),
      o_(options),
      progress_(progress) {
  cv::Mat q = MatFromImageU8(query);
  if (q.channels() == 4) cv::cvtColor(q, q, cv::COLOR_BGRA2BGR);
  query_bgr_ = q;
  query_grey_ = GreyOf(q);
  if (!query_mask.empty()) {
    query_mask_ = GreyOf(MatFromImageU8(query_mask));
    cv::threshold(query_mask_, query_mask_, 127, 255, cv::THRESH_BINARY);
  }
  query_center_ = Eigen::Vector2d((q.cols - 1) / 2.0, (q.rows - 1) / 2.0);
  valid_area_ = query_mask_.empty() ? static_cast<double>(q.total())
                                    : static_cast<double>(cv::countNonZero(query_mask_));
}

const cv::Mat& Registrar::LitMask() {
  if (!lit_mask_) lit_mask_ = WithoutDarkest(query_grey_, query_mask_, o_.fields_dark_fraction);
  return *lit_mask_;
}

// Prior mode: the prior verified at full detail within its window.
void Registrar::RunPrior(RegistrationReport* report, FineResult* best, double* second_ratio) {
  report->mode = "prior";
  Sim2 prior;
  if (hints_.satellite_from_query_prior) {
    prior = *hints_.satellite_from_query_prior;
  } else {
    // satellite_from_query: rotation angle (pixel frame) = -rotation_deg.
    prior = Sim2(*hints_.scale, RadFromDeg(-*hints_.rotation_deg), Eigen::Vector2d::Zero());
    prior.translation = *hints_.prior_center_px - prior * query_center_;
  }
  const double radius =
      hints_.prior_radius_px > 0 ? hints_.prior_radius_px : o_.default_prior_radius_px;
  const double ang = RadFromDeg(hints_.rotation_tolerance_deg) + hints_.scale_tolerance;
  *best = Verify(prior, radius, ang);
  RegistrationHypothesis h;
  h.stage = "prior";
  h.scale_hypothesis = prior.scale;
  h.sector_deg = RotationDegOf(prior);
  h.satellite_from_query = best->success ? best->satellite_from_query : prior;
  h.rotation_deg = RotationDegOf(h.satellite_from_query);
  h.scale = h.satellite_from_query.scale;
  h.num_matches = best->num_matches;
  h.num_inliers = best->num_inliers;
  h.verified = true;
  h.verified_inliers = best->num_inliers;
  h.dense_score = best->dense_score;
  report->hypotheses.push_back(h);
  *second_ratio = best->second_place_ratio;
}

// The search's candidates, distinct, best first.
std::vector<Registrar::Candidate> Registrar::DistinctCandidates() {
  std::sort(candidates_.begin(), candidates_.end(),
            [](const Candidate& a, const Candidate& b) { return a.inliers > b.inliers; });
  std::vector<Candidate> distinct;
  for (const Candidate& c : candidates_) {
    bool dup = false;
    for (const Candidate& d : distinct) {
      const double tol =
          std::max(8.0, 0.1 * d.model.scale * std::hypot(query_bgr_.cols, query_bgr_.rows));
      if (SameAnswer(c.model, d.model, query_center_, tol)) dup = true;
    }
    if (!dup) distinct.push_back(c);
  }
  return distinct;
}

// The strongest distinct candidates verified at full detail (result,
// hypothesis index), until one is clearly good with no runner-up close enough.
std::vector<std::pair<FineResult, int>> Registrar::VerifyCandidates(
    const std::vector<Candidate>& distinct, RegistrationReport* report) {
  std::vector<std::pair<FineResult, int>> verified;
  const double best_coarse = distinct.empty() ? 0 : distinct[0].inliers;
  for (size_t k = 0; k < distinct.size() && static_cast<int>(k) < o_.max_verified; ++k) {
    ThrowIfInterrupted("the verification of the candidates");
    const Candidate& c = distinct[k];
    if (k > 0 && (c.inliers < o_.verify_runner_up_ratio * best_coarse || c.inliers < 4)) break;
    const double radius = std::clamp(3.0 * c.rms_level_px * c.level_factor + 3 * c.level_factor,
                                     6.0, 40.0 * c.level_factor);
    FineResult fr = Verify(c.model, radius, RadFromDeg(o_.verify_rotation_tolerance_deg));
    RegistrationHypothesis& h = report->hypotheses[c.hypothesis];
    h.verified = true;
    h.verified_inliers = fr.success ? fr.num_inliers : 0;
    h.dense_score = fr.success ? fr.dense_score : 0;
    const bool clear = k == 0 && fr.success && fr.num_inliers >= o_.clear_verified_inliers &&
                       fr.dense_score >= 2 * o_.min_dense_score &&
                       fr.second_place_ratio < 1.0 - o_.max_second_ratio;
    if (fr.success) verified.emplace_back(std::move(fr), c.hypothesis);
    // Clearly good, and no runner-up close enough to compete: stop.
    if (clear &&
        (distinct.size() < 2 || distinct[1].inliers < o_.clear_runner_up_ratio * best_coarse))
      break;
  }
  return verified;
}

// Search mode: the search, then the verification of its strongest distinct
// candidates, ranked by score (inliers x dense agreement).
void Registrar::RunSearch(RegistrationReport* report, FineResult* best, double* second_ratio) {
  report->mode = "search";
  Search(report);
  const std::vector<Candidate> distinct = DistinctCandidates();
  ReportProgress(progress_, "register", 1, 2, "verifying");
  std::vector<std::pair<FineResult, int>> verified = VerifyCandidates(distinct, report);
  auto score = [&](const FineResult& f) {
    return HypothesisScore(f.num_inliers, f.dense_score, o_.dense_floor);
  };
  std::sort(verified.begin(), verified.end(),
            [&](const auto& x, const auto& y) { return score(x.first) > score(y.first); });
  if (verified.empty()) return;
  *best = verified[0].first;
  const auto tried = std::count_if(report->hypotheses.begin(), report->hypotheses.end(),
                                   [](const RegistrationHypothesis& h) { return h.verified; });
  log10_tests_ =
      std::log10(std::max(1.0, search_tests_) * std::max(1.0, static_cast<double>(tried)));
  const double best_score = std::max(1e-9, score(*best));
  *second_ratio = best->second_place_ratio;
  for (size_t k = 1; k < verified.size(); ++k) {
    const FineResult& fr = verified[k].first;
    // Two candidates that converge to the same answer are not competitors.
    if (SameAnswer(fr.satellite_from_query, best->satellite_from_query, query_center_,
                   std::max(8.0, 0.05 * fr.satellite_from_query.scale *
                                     std::hypot(query_bgr_.cols, query_bgr_.rows)))) {
      continue;
    }
    *second_ratio = std::max(*second_ratio, score(fr) / best_score);
  }
}

// The uncertainty of an answer of the features: the covariance of the
// similarity fit of its inliers (query px -> satellite px) at the answer.
RegistrationUncertainty Registrar::FeatureUncertainty(const FineResult& best) const {
  RegistrationUncertainty u;
  std::vector<Eigen::Vector2d> src, dst;
  for (const Correspondence& c : best.inliers) {
    src.push_back(c.query);
    dst.push_back(c.satellite);
  }
  Eigen::Matrix4d cov;
  if (!SimilarityFitCovariance(src, dst, best.satellite_from_query, &cov)) return u;
  const SimilarityUncertainty s =
      PropagateSimilarityCovariance(cov, best.satellite_from_query, query_center_);
  if (!s.success) return u;
  u.valid = true;
  u.center_sigma_px = s.point_sigma_px;
  u.scale_sigma_rel = s.scale_sigma_rel;
  u.rotation_sigma_deg = s.rotation_sigma_deg;
  u.method = "ceres_covariance_feature_inliers";
  return u;
}

// The answer of the features, through the gate.
void Registrar::FeatureAnswer(const FineResult& best, double second_ratio,
                              RegistrationReport* report) {
  report->method = "features";
  report->satellite_from_query = best.satellite_from_query;
  report->scale = best.satellite_from_query.scale;
  report->rotation_deg = RotationDegOf(best.satellite_from_query);
  report->num_matches = best.num_matches;
  report->num_inliers = best.num_inliers;
  report->inlier_ratio = best.num_matches ? best.num_inliers / double(best.num_matches) : 0;
  report->residual_px = best.rms_sat_px;
  report->second_best_ratio = second_ratio;
  report->dense_score = best.dense_score;
  std::vector<Eigen::Vector2d> qpts;
  for (const auto& c : best.inliers) qpts.push_back(c.query);
  report->coverage = valid_area_ > 0 ? std::min(1.0, ConvexHullArea(qpts) / valid_area_) : 0;
  report->inliers = best.inliers;
  report->center_px = best.satellite_from_query * query_center_;
  report->log10_nfa = best.log10_nfa_local + log10_tests_;
  report->uncertainty = FeatureUncertainty(best);
  GateInputs in = GateInputsOf(*report);
  // The residual is judged at the crop's level (in satellite pixels it grows
  // with the crop factor).
  in.residual_level_px = best.rms_crop_px;
  in.query_max_px = std::max(query_bgr_.cols, query_bgr_.rows);
  ApplyConfidenceGate(o_, hints_, in, report);
}

// The polish of an answer of the features by the dense refinement of the
// orientation fields; a disagreement of the two fits rejects the answer.
void Registrar::PolishDense(RegistrationReport* report) {
  const Stopwatch t0;
  // The coarse pass's wider basin corrects a feature fit off in scale or rotation.
  const DenseRefinement p = RefineDenseCoarseToFine(query_grey_, LitMask(), sat_,
                                                    report->satellite_from_query, o_.field_align);
  double shift = 0;
  if (p.success) {
    shift = LargestMove(report->satellite_from_query, p.satellite_from_query, query_bgr_.cols,
                        query_bgr_.rows);
    report->confidence_terms["dense_polish_shift_px"] = shift;
  }
  const double max_shift = MaxFitShift(report->scale);
  if (p.success && p.significance >= o_.min_dense_significance && shift > max_shift) {
    // Two independent fits of one place disagree (shadows of another sun,
    // a biased set of feature matches): which is right is not known.
    std::ostringstream why;
    why.precision(3);
    why << "the feature fit and the orientation-field fit disagree by " << shift
        << " satellite px (> " << max_shift << ")";
    report->status = "rejected";
    report->reason = why.str();
    report->confidence_terms["polish_agreement"] = 0.5 * max_shift / shift;
    report->confidence = std::min(report->confidence, 0.5 * max_shift / shift);
  } else if (p.success && p.significance >= o_.min_dense_significance &&
             PlausibleScale(p.satellite_from_query.scale)) {
    report->satellite_from_query = p.satellite_from_query;
    report->scale = p.satellite_from_query.scale;
    report->rotation_deg = RotationDegOf(p.satellite_from_query);
    report->center_px = p.satellite_from_query * query_center_;
    report->field_agreement = p.agreement;
    report->dense_refined = true;
  }
  report->confidence_terms["dense_polish_significance"] = p.significance;
  timings_["dense_polish"] += t0.Seconds();
}

RegistrationReport Registrar::Run() {
  const Stopwatch t_start;
  RegistrationReport report;
  report.query_center_px = query_center_;
  const bool full_prior = hints_.satellite_from_query_prior.has_value() ||
                          (hints_.prior_center_px && hints_.rotation_deg && hints_.scale);
  // 1. Prior mode, or the search and its verification.
  FineResult best;
  double second_ratio = 0;
  if (full_prior) {
    RunPrior(&report, &best, &second_ratio);
  } else {
    RunSearch(&report, &best, &second_ratio);
  }
  // 2. The answer of the features, gated, then polished.
  if (!best.success) {
    report.status = "rejected";
    report.reason = report.hypotheses.empty()
                        ? "no features to match"
                        : "no hypothesis survived verification at full detail";
  } else {
    FeatureAnswer(best, second_ratio, &report);
    if (report.ok() && o_.dense_refine) PolishDense(&report);
  }
  // 3. When the field alignment disagrees with a strong feature fit, the
  // fields are not asked again (they would find their own pose: a shadow
  // moved by another sun); a weak feature fit (a few matches across sources,
  // often biased) is left to the dense stage.
  const bool strong_disagreement = report.confidence_terms.count("polish_agreement") &&
                                   best.num_inliers >= o_.trusted_feature_inliers;
  if (!report.ok() && o_.dense_search && !strong_disagreement) DenseStage(&report);
  report.timings_s = timings_;
  report.time_s = t_start.Seconds();
  report.timings_s["total"] = report.time_s;
  return report;
}

}  // namespace internal

RegistrationReport Register(const ImageU8& query, const ImageU8& query_mask,
                            const RasterSource& satellite, const RegistrationHints& hints,
                            const RegisterOptions& options, const ProgressCallback& progress,
                            SatelliteIndex* index) {
  std::string error;
  if (!options.IsValid(&error)) throw UsageError("register options: " + error);
  if (!hints.IsValid(&error)) throw UsageError("register hints: " + error);
  // A broken invariant of the caller (LoadQueryImage never returns these).
  if (query.empty()) throw std::invalid_argument("register: empty query image");
  if (!query_mask.empty() &&
      (query_mask.width != query.width || query_mask.height != query.height)) {
    throw std::invalid_argument("register: the query mask's size differs from the query's");
  }
  std::unique_ptr<SatelliteIndex> own;
  if (!index) {
    own = std::make_unique<SatelliteIndex>(satellite, options);
    index = own.get();
  }
  internal::Registrar registrar(query, query_mask, index, hints, options, progress);
  RegistrationReport report = registrar.Run();
  ReportProgress(progress, "register", 2, 2, report.status);
  LogInfo("register: " + report.status + " inliers " + std::to_string(report.num_inliers) +
          " confidence " + std::to_string(report.confidence) +
          (report.reason.empty() ? "" : " (" + report.reason + ")"));
  return report;
}

}  // namespace geoalign
