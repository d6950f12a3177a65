#include "register/gate.h"

#include <algorithm>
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

GateInputs GateInputsOf(const RegistrationReport& r) {
  GateInputs in;
  in.num_inliers = r.num_inliers;
  in.inlier_ratio = r.inlier_ratio;
  in.coverage = r.coverage;
  in.second_best_ratio = r.second_best_ratio;
  in.residual_level_px = r.residual_px;
  in.dense_score = r.dense_score;
  in.scale = r.scale;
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
  double s_lo = o.min_scale / o.scale_slack, s_hi = o.max_scale * o.scale_slack;
  if (hints.scale) {
    s_lo = *hints.scale / (1 + hints.scale_tolerance) / o.hinted_scale_slack;
    s_hi = *hints.scale * (1 + hints.scale_tolerance) * o.hinted_scale_slack;
  }
  terms["scale"] = (in.scale >= s_lo && in.scale <= s_hi) ? 1.0 : 0.0;
  const std::string worst = GateVerdict(terms, o.min_confidence, r);
  r->confidence_terms["residual_level_px"] = in.residual_level_px;
  if (r->ok()) return;
  r->reason = GateReason(worst, o, in, r->confidence);
}

}  // namespace geoalign
