#pragma once
// Registration of a nadir image (photo or render, "query") to a wide-area
// georeferenced raster ("satellite"), read only through core's RasterSource.
//
// Frames: "query" = query pixels at full resolution, "satellite" = satellite
// pixels at full resolution (both: x right, y down, top-left pixel centre at
// (0, 0)). The answer is the similarity `satellite_from_query`.
//
// Method (design.md): both sides grey + CLAHE; a search over scale hypotheses
// (factor-2 pyramid levels of the query against a downsampled satellite; one
// level when the scale is known) and rotation sectors (keypoint orientation
// differences), each with ratio-tested mutual matches and a RANSAC similarity;
// the best hypotheses verified by guided matching at full detail inside a
// small window around each point's predicted landing point (the prior mode of
// the GNSS-correction paper, which is also used directly when a prior is
// given), Ceres (Huber) refinement; then a confidence gate; the answer
// polished by dense alignment of orientation fields. When the features give
// no answer that passes the gate, the dense stage (register/dense_search.h)
// searches rotation x scale x translation by correlating orientation fields,
// with a gate of its own.
//
// The public entry of register/: Register(), its options and hints
// (register/options.h), its report, and the satellite index that keeps the
// satellite's features across queries (register/satellite_index.h). No OpenCV
// type in these headers; the stages live in register/registrar.h (internal).

#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/image.h"
#include "core/progress.h"
#include "core/transforms.h"
#include "register/options.h"
#include "register/satellite_index.h"

namespace geoalign {

struct RegistrationHypothesis {
  std::string stage;            // "search", "second-place", "prior", "dense"
  double scale_hypothesis = 0;  // the scale level tried (satellite px per query px)
  double sector_deg = 0;        // centre of the rotation sector tried (CCW)
  int num_matches = 0;
  int num_inliers = 0;
  double rotation_deg = 0;  // of the fitted model (CCW)
  double scale = 0;
  Sim2 satellite_from_query;
  bool verified = false;  // checked at full detail
  int verified_inliers = 0;
  double dense_score = 0;   // GradientAgreement after verification (dense stage: field agreement)
  double significance = 0;  // dense stage: DenseRefinement::significance
};

struct Correspondence {
  Eigen::Vector2d query;      // query pixels
  Eigen::Vector2d satellite;  // satellite pixels
};

// The registration's 1-sigma uncertainty (valid whenever the status is ok).
struct RegistrationUncertainty {
  bool valid = false;
  // The query centre mapped into the satellite (satellite pixels, per axis:
  // the square root of the mean of the two axes' variances).
  double center_sigma_px = 0;
  double scale_sigma_rel = 0;  // relative
  double rotation_sigma_deg = 0;
  // How: "ceres_covariance_feature_inliers" (the similarity fit of the
  // verified inliers, residual variance from them) or
  // "ceres_covariance_field_alignment" (the dense least squares of the
  // orientation fields, its samples' correlation area counted).
  std::string method;
};

struct RegistrationReport {
  std::string status = "rejected";  // "ok" or "rejected"
  std::string reason;
  std::string mode;    // "search" or "prior"
  std::string method;  // "features" or "dense": which stage found the answer
  Sim2 satellite_from_query;
  double scale = 0;
  double rotation_deg = 0;  // CCW on screen
  int num_matches = 0;
  int num_inliers = 0;
  double inlier_ratio = 0;
  double confidence = 0;
  // log10 of the answer's a-contrario number of false alarms (gate.h
  // Log10Nfa; the dense stage's from its significance): the expected number of
  // answers this good by chance among everything the search tried.
  double log10_nfa = 0;
  RegistrationUncertainty uncertainty;
  double residual_px = 0;  // RMS of inliers, satellite pixels
  double coverage = 0;
  double second_best_ratio = 0;  // score (inliers x dense) of the second distinct answer / best
  double dense_score = 0;        // GradientAgreement of the answer
  double field_agreement = 0;    // orientation-field agreement (dense stage)
  bool dense_refined = false;    // polished (features) or found (dense) by the orientation fields
  Eigen::Vector2d query_center_px = Eigen::Vector2d::Zero();  // query centre
  Eigen::Vector2d center_px = Eigen::Vector2d::Zero();        // its satellite position
  std::map<std::string, double> confidence_terms;
  std::vector<RegistrationHypothesis> hypotheses;
  std::vector<Correspondence> inliers;
  std::map<std::string, double> timings_s;
  double time_s = 0;

  bool ok() const { return status == "ok"; }
};

// The whole registration. `query` is RGB or grey; `query_mask` 1 channel
// (255 valid; empty = all valid). Never throws for a registration that fails:
// the report says "rejected" and why. Throws UsageError (core/error.h, exit 2)
// naming the option for invalid options or hints; std::invalid_argument for
// an empty query or a mask of another size (a broken invariant of the caller).
RegistrationReport Register(const ImageU8& query, const ImageU8& query_mask,
                            const RasterSource& satellite, const RegistrationHints& hints,
                            const RegisterOptions& options,
                            const ProgressCallback& progress = nullptr,
                            SatelliteIndex* index = nullptr);

}  // namespace geoalign
