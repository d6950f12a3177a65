// The dense stage of Registrar (registrar.h): when the features give no
// answer that passes the gate, orientation-field correlation over rotation x
// scale x translation (register/dense_search.h), refinement of the strongest
// distinct poses, a check without the query's own shadows, and its own gate.

#include <algorithm>
#include <cmath>
#include <sstream>

#include <opencv2/core.hpp>

#include "core/cancel.h"
#include "register/gate.h"
#include "register/image_util.h"
#include "register/registrar.h"

namespace geoalign::internal {

namespace {
// The field's smoothing at the fine refinement (RefineDenseCoarseToFine), level pixels.
constexpr double kDenseNfaSigmaPx = 1.5;
}  // namespace

// Scales searched, as narrowed by the hints; *hi the largest.
std::vector<double> Registrar::DenseScales(double* hi_out) const {
  const int qw = query_bgr_.cols, qh = query_bgr_.rows;
  const std::optional<Sim2>& prior = hints_.satellite_from_query_prior;
  double lo = SearchMinScale(o_, std::max(qw, qh)), hi = o_.max_scale;
  if (hints_.scale) {
    lo = *hints_.scale / (1 + hints_.scale_tolerance);
    hi = *hints_.scale * (1 + hints_.scale_tolerance);
  } else if (prior) {
    lo = prior->scale / o_.prior_scale_range;
    hi = prior->scale * o_.prior_scale_range;
  }
  std::vector<double> scales;
  for (double v = lo; v <= hi * 1.0001; v *= o_.dense.scale_step) {
    if (!hints_.scale && !prior &&
        v * std::min(qw, qh) >
            o_.max_footprint_over_raster * std::max(sat_.Width(), sat_.Height())) {
      continue;
    }
    scales.push_back(v);
  }
  *hi_out = hi;
  return scales;
}

// Rotations searched: around the heading (hint or prior), or the whole sweep.
std::vector<double> Registrar::DenseRotations() const {
  const std::optional<Sim2>& prior = hints_.satellite_from_query_prior;
  std::optional<double> heading = hints_.rotation_deg;
  double heading_tol = hints_.rotation_tolerance_deg;
  if (!heading && prior) {
    heading = RotationDegOf(*prior);
    heading_tol = std::max(heading_tol, o_.prior_heading_tolerance_deg);
  }
  std::vector<double> rotations;
  const double step = o_.dense.rotation_step_deg;
  if (heading) {
    const double half = heading_tol + 0.5 * step;
    const int n = static_cast<int>(std::ceil(2 * half / step));
    for (int k = 0; k <= n; ++k)
      rotations.push_back(WrapDegrees360(*heading - half + 2 * half * k / n));
  } else {
    for (double d = 0; d < 360 - 1e-9; d += step) rotations.push_back(d);
  }
  return rotations;
}

// Refinement of each candidate, coarse then fine; each recorded as a
// hypothesis. The plausible ones (scale, prior window).
std::vector<RefinedPose> Registrar::RefineDenseCandidates(
    const std::vector<DenseCandidate>& candidates, RegistrationReport* report) {
  // Each candidate's refinement is independent: side by side on the
  // threads (the raster's reads are serialised by its lock), then taken in
  // the candidates' order, so the answer does not depend on the threads.
  std::vector<DenseRefinement> results(candidates.size());
  cv::parallel_for_(cv::Range(0, static_cast<int>(candidates.size())), [&](const cv::Range& range) {
    for (int k = range.start; k < range.end; ++k) {
      if (InterruptRequested()) return;  // thrown after the loop (not through OpenCV's threads)
      results[k] = RefineDenseCoarseToFine(query_grey_, query_mask_, sat_,
                                           candidates[k].satellite_from_query, o_.field_align);
    }
  });
  ThrowIfInterrupted("the dense refinement");
  std::vector<RefinedPose> refined;
  for (size_t k = 0; k < candidates.size(); ++k) {
    const DenseCandidate& c = candidates[k];
    const DenseRefinement& r = results[k];
    RegistrationHypothesis h;
    h.stage = "dense";
    h.scale_hypothesis = c.scale;
    h.sector_deg = c.rotation_deg;
    h.satellite_from_query = r.success ? r.satellite_from_query : c.satellite_from_query;
    h.rotation_deg = RotationDegOf(h.satellite_from_query);
    h.scale = h.satellite_from_query.scale;
    h.num_matches = r.num_samples;
    h.num_inliers = r.num_agreeing;
    h.verified = r.success;
    h.verified_inliers = r.num_agreeing;
    h.dense_score = r.agreement;
    h.significance = r.significance;
    report->hypotheses.push_back(h);
    if (!r.success || !PlausibleScale(r.satellite_from_query.scale) ||
        !InsidePrior(r.satellite_from_query, 3 * r.level_factor)) {
      continue;
    }
    refined.push_back({r, c.score});
  }
  return refined;
}

// The dense gate (same form as the feature gate: each term 0.5 at its
// threshold), and the report of the dense answer.
void Registrar::DenseGate(const std::vector<RefinedPose>& refined, const DenseRefinement& best,
                          double shadow_move, double lit_shift, double restart_significance,
                          double max_shift, RegistrationReport* report) {
  const int qw = query_bgr_.cols, qh = query_bgr_.rows;
  const std::string feature_reason = report->reason;
  double second = 0;
  const double tol = std::max(8.0, 0.05 * best.satellite_from_query.scale * std::hypot(qw, qh));
  for (const RefinedPose& other : refined) {
    if (SameAnswer(other.r.satellite_from_query, best.satellite_from_query, query_center_, tol))
      continue;
    second = std::max(second, other.r.significance);
  }
  const double second_ratio = best.significance > 0 ? second / best.significance : 1.0;
  std::map<std::string, double> terms;
  terms["significance"] = GateAbove(best.significance, o_.min_dense_significance);
  if (o_.min_dense_agreement > 0)
    terms["agreement"] = GateAbove(best.agreement, o_.min_dense_agreement);
  // A-contrario: the significance is a z-score of the field correlation
  // (agreement x sqrt(independent samples)); its normal tail, times the
  // rotations x scales x independent positions (a cell of the field's
  // correlation area, 4 pi sigma^2 at the refinement's level) correlated.
  {
    const double area = dense_region_.empty() ? static_cast<double>(sat_.Width()) * sat_.Height()
                                              : static_cast<double>(dense_region_.area());
    const double cell =
        4 * M_PI * kDenseNfaSigmaPx * kDenseNfaSigmaPx * best.level_factor * best.level_factor;
    report->log10_nfa = std::log10(std::max(1.0, dense_tests_ * std::max(1.0, area / cell))) +
                        Log10NormalTail(best.significance);
    if (o_.nfa_gate) terms["nfa"] = GateNfa(report->log10_nfa, o_.max_log10_nfa);
  }
  terms["margin"] = GateAbove(1.0 - second_ratio, 1.0 - o_.max_dense_second_ratio);
  report->confidence_terms.clear();
  if (restart_significance > 0)
    report->confidence_terms["dense_restart_from_lit"] = restart_significance;
  if (lit_shift > 0) report->confidence_terms["dense_lit_shift_px"] = lit_shift;
  report->confidence_terms["dense_second_ratio"] = second_ratio;
  report->confidence_terms["dense_agreement"] = best.agreement;
  report->confidence_terms["dense_significance"] = best.significance;
  report->confidence_terms["log10_nfa"] = report->log10_nfa;
  report->confidence_terms["dense_search_score"] = refined[0].search_score;
  report->method = "dense";
  report->satellite_from_query = best.satellite_from_query;
  report->scale = best.satellite_from_query.scale;
  report->rotation_deg = RotationDegOf(best.satellite_from_query);
  report->num_matches = best.num_samples;
  report->num_inliers = best.num_agreeing;
  report->inlier_ratio = best.num_samples ? best.num_agreeing / double(best.num_samples) : 0;
  report->residual_px = 0;
  report->coverage = 0;
  report->inliers.clear();
  report->second_best_ratio = second_ratio;
  report->field_agreement = best.agreement;
  report->dense_score = best.agreement;
  report->dense_refined = true;
  report->center_px = best.satellite_from_query * query_center_;
  report->uncertainty = {};
  if (best.uncertainty.success) {
    report->uncertainty.valid = true;
    report->uncertainty.center_sigma_px = best.uncertainty.point_sigma_px;
    report->uncertainty.scale_sigma_rel = best.uncertainty.scale_sigma_rel;
    report->uncertainty.rotation_sigma_deg = best.uncertainty.rotation_sigma_deg;
    report->uncertainty.method = "ceres_covariance_field_alignment";
  }
  if (shadow_move > max_shift) terms["lit_agreement"] = 0.5 * max_shift / shadow_move;
  const std::string worst = GateVerdict(terms, o_.min_confidence, report);
  if (report->ok()) return;
  std::ostringstream why;
  why.precision(3);
  why << feature_reason << "; dense stage: ";
  if (worst == "margin") {
    why << "ambiguous: a distinct pose has " << second_ratio << " of the best's significance (> "
        << o_.max_dense_second_ratio << ")";
  } else if (worst == "nfa") {
    why << "a pose this significant arises by chance among the poses correlated (log10 NFA "
        << report->log10_nfa << " > " << o_.max_log10_nfa << ")";
  } else if (worst == "agreement") {
    why << "field agreement " << best.agreement << " under " << o_.min_dense_agreement
        << ": too little of the query's structure agrees (significance " << best.significance
        << " from its many samples)";
  } else if (worst == "lit_agreement") {
    why << "the fit without the query's darkest " << o_.fields_dark_fraction
        << " (its shadows) lies " << shadow_move << " satellite px away (> " << max_shift << ")";
  } else {
    why << "significance " << best.significance << " under " << o_.min_dense_significance
        << " (field agreement " << best.agreement << ")";
  }
  why << "; confidence " << report->confidence << " < " << o_.min_confidence;
  report->reason = why.str();
}

// The fields' fit again without the query's darkest share: when its own
// shadows, cast elsewhere by the satellite's sun, carried the fit, the two
// disagree (cross-source pairs lose too much without their dark areas
// (water, dark fields) to be searched that way from the start). Then the
// whole query's fit is restarted from there: a more significant optimum
// found there replaces the one the shadows held (*best); otherwise the answer
// is refused by the gate.
LitCheck Registrar::CheckWithoutShadows(double max_shift, DenseRefinement* best) {
  const int qw = query_bgr_.cols, qh = query_bgr_.rows;
  LitCheck c;
  if (!(o_.fields_dark_fraction > 0)) return c;
  const DenseRefinement lit = RefineDenseCoarseToFine(query_grey_, LitMask(), sat_,
                                                      best->satellite_from_query, o_.field_align);
  if (!lit.success || !(lit.significance >= o_.min_dense_significance)) return c;
  c.shadow_move = LargestMove(best->satellite_from_query, lit.satellite_from_query, qw, qh);
  c.lit_shift = c.shadow_move;
  if (!(c.shadow_move > max_shift)) return c;
  const DenseRefinement again = RefineDenseCoarseToFine(query_grey_, query_mask_, sat_,
                                                        lit.satellite_from_query, o_.field_align);
  if (again.success && again.significance > best->significance &&
      PlausibleScale(again.satellite_from_query.scale) &&
      InsidePrior(again.satellite_from_query, 3 * again.level_factor)) {
    c.restart_significance = again.significance;
    *best = again;
    c.shadow_move = LargestMove(best->satellite_from_query, lit.satellite_from_query, qw, qh);
  }
  // Otherwise refused by the gate: back where it was (the whole query's fit
  // may have no optimum where the truth is when shadows dominate it), or a
  // second, weaker optimum.
  return c;
}

void Registrar::DenseStage(RegistrationReport* report) {
  const Stopwatch t0;
  const int qw = query_bgr_.cols, qh = query_bgr_.rows;
  const std::optional<Sim2>& prior = hints_.satellite_from_query_prior;
  // 1. Scales, rotations and region, as narrowed by the hints.
  double hi = 0;
  const std::vector<double> scales = DenseScales(&hi);
  const std::vector<double> rotations = DenseRotations();
  cv::Rect region;  // empty: the whole raster
  std::optional<Eigen::Vector2d> centre = hints_.prior_center_px;
  double radius = hints_.prior_radius_px;
  if (!centre && prior) {
    centre = *prior * query_center_;
    radius = hints_.prior_radius_px > 0 ? hints_.prior_radius_px : o_.default_prior_radius_px;
  }
  if (centre) {
    const double reach = radius + hi * 0.625 * std::hypot(qw, qh) + 32;
    region = WindowAround(*centre, reach, sat_.Width(), sat_.Height());
    if (region.empty()) return;
  }
  dense_region_ = region;
  // The hypotheses the answer could have come from: the whole grid, also when
  // the search is coarse to fine (its coarse pass chooses among all of them).
  dense_tests_ = static_cast<double>(scales.size()) * static_cast<double>(rotations.size());
  // 2. The search.
  ReportProgress(progress_, "register", 1, 2, "dense search");
  const std::vector<DenseCandidate> candidates = DenseSearch(
      query_grey_, query_mask_, sat_, region, scales, rotations, o_.dense, &levels_.dense());
  timings_["dense_search"] += t0.Seconds();
  // 3. Refinement of each candidate.
  const Stopwatch t1;
  std::vector<RefinedPose> refined = RefineDenseCandidates(candidates, report);
  timings_["dense_refine"] += t1.Seconds();
  if (refined.empty()) {
    report->reason = report->reason + "; dense stage: no pose survived refinement";
    return;
  }
  std::stable_sort(refined.begin(), refined.end(), [](const RefinedPose& a, const RefinedPose& b) {
    return a.r.significance > b.r.significance;
  });
  DenseRefinement best = refined[0].r;
  // 4. The fit again without the query's own shadows.
  const double max_shift = MaxFitShift(best.satellite_from_query.scale);
  const LitCheck lit = CheckWithoutShadows(max_shift, &best);
  // 5. The dense gate.
  DenseGate(refined, best, lit.shadow_move, lit.lit_shift, lit.restart_significance, max_shift,
            report);
}

}  // namespace geoalign::internal
