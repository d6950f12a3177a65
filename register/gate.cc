#include "register/gate.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

namespace geoalign {

namespace {

// Why the feature gate refused, from its least term.
std::string GateReason(const std::string& worst, const RegisterOptions& o, const GateInputs& in,
                       double confidence) {
  std::ostringstream why;
  why.precision(3);
  if (worst == "inliers") {
    why << "too few inliers (" << in.num_inliers << " < " << o.min_inliers << ")";
  } else if (worst == "inlier_ratio") {
    why << "inlier ratio " << in.inlier_ratio << " under " << o.min_inlier_ratio;
  } else if (worst == "coverage") {
    why << "inliers cover " << in.coverage << " of the query (< " << o.min_coverage << ")";
  } else if (worst == "margin") {
    why << "ambiguous: a distinct hypothesis has " << in.second_best_ratio
        << " of the best's inliers (> " << o.max_second_ratio << ")";
  } else if (worst == "dense") {
    why << "the warped query does not look like the satellite there (dense agreement "
        << in.dense_score << " < " << o.min_dense_score << ")";
  } else if (worst == "nfa") {
    why << "a consensus this good arises by chance among the hypotheses tried (log10 NFA "
        << in.log10_nfa << " > " << o.max_log10_nfa << ")";
  } else if (worst == "residual") {
    why << "residual " << in.residual_level_px << " px over " << o.max_residual_px << " px";
  } else {
    why << "implausible scale " << in.scale;
  }
  why << "; confidence " << confidence << " < " << o.min_confidence;
  return why.str();
}

}  // namespace

double GateBelow(double v, double t) { return t / (std::max(0.0, v) + t); }

double Log10Nfa(int n, int k, int sample, double log10_p, double log10_tests) {
  if (k < sample || n < k || n <= sample) return std::numeric_limits<double>::infinity();
  auto log10_choose = [](int a, int b) {
    return (std::lgamma(a + 1.0) - std::lgamma(b + 1.0) - std::lgamma(a - b + 1.0)) /
           std::log(10.0);
  };
  return log10_tests + std::log10(static_cast<double>(n - sample)) + log10_choose(n, k) +
         log10_choose(k, sample) + (k - sample) * std::min(0.0, log10_p);
}

double Log10NormalTail(double z) {
  const double tail = 0.5 * std::erfc(z / std::sqrt(2.0));
  if (tail > 1e-300) return std::log10(tail);
  // Mills ratio: P(Z > z) ~ phi(z) / z for large z.
  return (-0.5 * z * z - std::log(z * std::sqrt(2 * M_PI))) / std::log(10.0);
}

GateInputs GateInputsOf(const RegistrationReport& r) {
  GateInputs in;
  in.num_inliers = r.num_inliers;
  in.inlier_ratio = r.inlier_ratio;
  in.coverage = r.coverage;
  in.second_best_ratio = r.second_best_ratio;
  in.residual_level_px = r.residual_px;
  in.dense_score = r.dense_score;
  in.scale = r.scale;
  in.log10_nfa = r.log10_nfa;
  return in;
}

std::string GateVerdict(const std::map<std::string, double>& terms, double min_confidence,
                        RegistrationReport* r) {
  double conf = 1.0;
  std::string worst;
  for (const auto& [k, v] : terms) {
    if (v < conf) {
      conf = v;
      worst = k;
    }
  }
  r->confidence = conf;
  for (const auto& [k, v] : terms) r->confidence_terms[k] = v;
  r->status = conf >= min_confidence ? "ok" : "rejected";
  if (r->ok()) r->reason.clear();
  return worst;
}

void ApplyConfidenceGate(const RegisterOptions& o, const RegistrationHints& hints,
                         const GateInputs& in, RegistrationReport* r) {
  std::map<std::string, double> terms;
  terms["inliers"] = GateAbove(in.num_inliers, o.min_inliers);
  terms["inlier_ratio"] = GateAbove(in.inlier_ratio, o.min_inlier_ratio);
  terms["coverage"] = GateAbove(in.coverage, o.min_coverage);
  terms["margin"] = GateAbove(1.0 - in.second_best_ratio, 1.0 - o.max_second_ratio);
  terms["residual"] = GateBelow(in.residual_level_px, o.max_residual_px);
  terms["dense"] = GateAbove(in.dense_score, o.min_dense_score);
  double s_lo = SearchMinScale(o, in.query_max_px) / o.scale_slack,
         s_hi = o.max_scale * o.scale_slack;
  if (hints.scale) {
    s_lo = *hints.scale / (1 + hints.scale_tolerance) / o.hinted_scale_slack;
    s_hi = *hints.scale * (1 + hints.scale_tolerance) * o.hinted_scale_slack;
  }
  terms["scale"] = (in.scale >= s_lo && in.scale <= s_hi) ? 1.0 : 0.0;
  if (o.nfa_gate) terms["nfa"] = GateNfa(in.log10_nfa, o.max_log10_nfa);
  const std::string worst = GateVerdict(terms, o.min_confidence, r);
  r->confidence_terms["residual_level_px"] = in.residual_level_px;
  r->confidence_terms["log10_nfa"] = in.log10_nfa;
  if (r->ok()) return;
  r->reason = GateReason(worst, o, in, r->confidence);
}

}  // namespace geoalign
