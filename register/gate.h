#pragma once
// The confidence gates of registration: each term is 0.5 at its threshold,
// the confidence is the least term, and the answer is ok when that reaches
// RegisterOptions::min_confidence.

#include <algorithm>
#include <cmath>
#include <map>
#include <string>

#include "register/options.h"
#include "register/register.h"

namespace geoalign {

// What the feature gate judges, taken explicitly (not read back from a report).
struct GateInputs {
  int num_inliers = 0;
  double inlier_ratio = 0;
  double coverage = 0;           // inliers' convex hull / valid query area
  double second_best_ratio = 0;  // second distinct answer's score / best's
  // RMS of the inliers at the crop's level (in satellite pixels it grows with
  // the crop factor).
  double residual_level_px = 0;
  double dense_score = 0;
  double scale = 0;         // satellite px per query px
  double log10_nfa = 0;     // the a-contrario number of false alarms (Log10Nfa)
  double query_max_px = 0;  // the query's longer side (0: unknown, min_scale alone)
};

// The least scale searched and plausible without a hint: min_scale, or lower
// where the query's longer side (pixels) covers min_footprint_px satellite
// pixels at a lower scale.
inline double SearchMinScale(const RegisterOptions& o, double query_max_px) {
  return query_max_px > 0 ? std::min(o.min_scale, o.min_footprint_px / query_max_px) : o.min_scale;
}

// log10 of the a-contrario number of false alarms of a consensus set
// (Moisan & Stival 2004, "A probabilistic criterion to detect rigid point
// matches between two images"; AC-RANSAC as OpenMVG computes it): k of n
// matches within the inlier radius of a model fitted to `sample` of them,
// when a match of an unrelated image would land there with probability
// 10^log10_p, among 10^log10_tests hypotheses tried:
//   NFA = tests x (n - sample) x C(n, k) x C(k, sample) x p^(k - sample).
// (n - sample) counts the choices of k; C(k, sample) the samples that give
// the same set. +inf when k < sample or n < k.
double Log10Nfa(int n, int k, int sample, double log10_p, double log10_tests);

// log10 of the standard normal's upper tail P(Z > z) (asymptotic where erfc
// underflows).
double Log10NormalTail(double z);

// The a-contrario gate term: 0.5 at log10_nfa = max_log10_nfa, 0.91 three
// decades under it, 0.09 three decades over.
inline double GateNfa(double log10_nfa, double max_log10_nfa) {
  return 1.0 / (1.0 + std::pow(10.0, (log10_nfa - max_log10_nfa) / 3.0));
}

// The figures of `report` (residual_px as the level residual: a report whose
// crop is at full resolution).
GateInputs GateInputsOf(const RegistrationReport& report);

// The feature gate: fills confidence, confidence_terms (the terms and
// residual_level_px), status and reason (cleared when ok).
void ApplyConfidenceGate(const RegisterOptions& options, const RegistrationHints& hints,
                         const GateInputs& inputs, RegistrationReport* report);

// The gate's verdict from its terms (each 0.5 at its threshold): the least
// term is the confidence, and the answer is ok when it reaches min_confidence.
// Writes the terms, confidence and status (clearing the reason when ok);
// returns the least term's name, for the reason.
std::string GateVerdict(const std::map<std::string, double>& terms, double min_confidence,
                        RegistrationReport* report);

// Gate terms: 0.5 at the threshold t, towards 1 above (Above) or below (Below) it.
inline double GateAbove(double v, double t) { return v <= 0 ? 0.0 : v / (v + t); }
double GateBelow(double v, double t);

}  // namespace geoalign
