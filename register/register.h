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

#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/image.h"
#include "core/progress.h"
#include "core/transforms.h"
#include "register/dense_search.h"
#include "register/features.h"

namespace geoalign {

struct RegisterOptions {
  FeatureOptions features;  // RootSIFT by default; AKAZE and ORB selectable
  MatchOptions matching;    // verification: ratio 0.85 + mutual check
  // Search: each query point's this many nearest satellite points vote
  // (0 = the ratio + mutual matches of `matching`).
  int search_knn = 2;
  // CLAHE of both sides: clip limit and tile size in pixels.
  double clahe_clip_limit = 2.0;
  int clahe_tile_px = 64;

  // Search. The query is matched at about this size (longer side, pixels).
  int search_query_px = 640;
  // The satellite is searched at a pyramid level of at most this many
  // megapixels (whole raster, or the prior window); detail comes back in the
  // verification at full resolution.
  double search_max_megapixels = 2.0;
  // ... except that a query covering fewer level pixels than this (longer
  // side) is searched one level finer (at most 4x those megapixels).
  double min_search_footprint_px = 160;
  // Scale range searched without a scale hint: satellite pixels per query pixel.
  double min_scale = 1.0 / 8.0;
  double max_scale = 8.0;
  // Rotation sectors (the rotation sweep): keypoint orientation differences are
  // split into this many overlapping sectors, each fitted separately;
  // 1 = all matches in one fit.
  int rotation_steps = 4;
  double rotation_sector_margin_deg = 15.0;
  // RANSAC inlier threshold at the search level (pixels) and trial budget.
  double ransac_threshold_px = 3.0;
  int ransac_max_trials = 5000;
  // Early exit: stop trying scales once a hypothesis has this inlier ratio
  // (of the scale's matches) and at least early_exit_min_inliers inliers.
  double early_exit_inlier_ratio = 0.15;
  int early_exit_min_inliers = 40;
  // Runners-up are verified at full detail when their inliers reach this share
  // of the best's; at most max_verified distinct candidates in all.
  double verify_runner_up_ratio = 0.25;
  int max_verified = 4;
  // ... but none after the first when it is clearly good (this many verified
  // inliers, twice the dense threshold, no second place in its window) and the
  // runner-up found under this share of its search inliers.
  int clear_verified_inliers = 100;
  double clear_runner_up_ratio = 0.5;
  // A search fit is kept only when its scale is within this many octaves of
  // the scale level that found it (each level has its own chance); and a level
  // is not tried when the query would cover more than this many times the
  // raster's longer side.
  double max_scale_octaves_from_level = 1.0;
  double max_footprint_over_raster = 1.5;

  // Verification / refinement at full detail.
  int fine_max_px = 1024;          // the satellite crop's longer side at most
  double fine_threshold_px = 2.0;  // inlier threshold, crop pixels
  bool ceres_refine = true;
  double huber_px = 1.0;
  // An answer of the features is polished by the dense refinement of the
  // orientation fields (register/dense_search.h RefineDense), when that
  // converges with at least min_dense_significance: sub-pixel, and across
  // sources, where feature positions are not.
  bool dense_refine = true;
  // When the polish would move the answer by more than this (satellite px,
  // the most at the corners and centre; at least 1.5 query px), the two fits
  // disagree and the answer is rejected.
  double max_polish_shift_px = 3.0;
  // ... and then the dense stage searches again only when the feature fit had
  // fewer verified inliers than this (a weak fit, which the fields overrule).
  int trusted_feature_inliers = 60;
  // The darkest share of the query that the polish leaves out: its own
  // shadows, which the satellite's sun casts elsewhere, and which otherwise
  // pull the fit by their displacement. A dense-stage answer is fitted again
  // without it; when the two are further apart than max_polish_shift_px, the
  // whole query's fit restarts from there, and the answer is rejected unless
  // that finds a more significant optimum. 0 = none left out, no check.
  // At 0.25 the benchmark's moved-shadows tier gains (0.85-0.90 right, no wrong
  // answers, against 0.75-0.80 with 3-4 wrong at 0).
  double fields_dark_fraction = 0.25;
  // Window of the prior mode when a full prior similarity is given without a
  // radius: pixels of the satellite.
  double default_prior_radius_px = 60;

  // Confidence gate; each term is 0.5 at its threshold, confidence = the least.
  int min_inliers = 20;
  double min_inlier_ratio = 0.12;
  double min_coverage = 0.12;      // inliers' convex hull / valid query area
  double max_second_ratio = 0.65;  // second distinct hypothesis / best
  double max_residual_px = 2.5;    // RMS, satellite pixels at the crop's level
  // Dense agreement of the warped query with the satellite (GradientAgreement):
  // a wrong place scores about 0. Hypotheses are ranked, and the margin is
  // measured, by inliers x max(dense, dense_floor).
  double min_dense_score = 0.15;
  double dense_floor = 0.02;
  double min_confidence = 0.5;

  // The dense stage (register/dense_search.h): when the features give no
  // answer that passes the gate, orientation-field correlation over rotation x
  // scale x translation, then dense refinement (Ceres) of the strongest
  // distinct poses. Its own gate: the field agreement of the answer, and its
  // margin over the second distinct pose.
  bool dense_search = true;
  DenseSearchOptions dense;
  double min_dense_significance = 7.0;  // DenseRefinement::significance; 0.5 at this
  double max_dense_second_ratio = 0.65;  // second distinct pose's significance / best's

  int num_threads = 0;  // 0 = all cores
  uint64_t seed = 42;

  bool IsValid(std::string* error) const;
};

// Optional knowledge; each narrows the search but none is required.
struct RegistrationHints {
  // Satellite pixels per query pixel (query GSD / satellite ground GSD).
  std::optional<double> scale;
  double scale_tolerance = 0.2;  // relative
  // Rotation of satellite_from_query, degrees counter-clockwise on screen
  // (contract.md; rotation_deg = -yaw_deg).
  std::optional<double> rotation_deg;
  double rotation_tolerance_deg = 10.0;
  // Where the query centre should land, satellite pixels, within the radius.
  std::optional<Eigen::Vector2d> prior_center_px;
  double prior_radius_px = 0;
  // A full prior (e.g. GPS-derived); searched around within prior_radius_px
  // (or options.default_prior_radius_px).
  std::optional<Sim2> satellite_from_query_prior;

  bool IsValid(std::string* error) const;
};

struct RegistrationHypothesis {
  std::string stage;           // "search", "second-place", "prior", "dense"
  double scale_hypothesis = 0;  // the scale level tried (satellite px per query px)
  double sector_deg = 0;       // centre of the rotation sector tried (CCW)
  int num_matches = 0;
  int num_inliers = 0;
  double rotation_deg = 0;  // of the fitted model (CCW)
  double scale = 0;
  Sim2 satellite_from_query;
  bool verified = false;  // checked at full detail
  int verified_inliers = 0;
  double dense_score = 0;  // GradientAgreement after verification (dense stage: field agreement)
  double significance = 0;  // dense stage: DenseRefinement::significance
};

struct Correspondence {
  Eigen::Vector2d query;      // query pixels
  Eigen::Vector2d satellite;  // satellite pixels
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
  double residual_px = 0;  // RMS of inliers, satellite pixels
  double coverage = 0;
  double second_best_ratio = 0;  // score (inliers x dense) of the second distinct answer / best
  double dense_score = 0;        // GradientAgreement of the answer
  double field_agreement = 0;    // orientation-field agreement (dense stage)
  bool dense_refined = false;  // polished (features) or found (dense) by the orientation fields
  Eigen::Vector2d query_center_px = Eigen::Vector2d::Zero();  // query centre
  Eigen::Vector2d center_px = Eigen::Vector2d::Zero();        // its satellite position
  std::map<std::string, double> confidence_terms;
  std::vector<RegistrationHypothesis> hypotheses;
  std::vector<Correspondence> inliers;
  std::map<std::string, double> timings_s;
  double time_s = 0;

  bool ok() const { return status == "ok"; }
};

// Satellite features per pyramid level and region, computed on demand through
// RasterSource::Read (tiles, reduced resolution), and kept for further queries
// against the same raster. Not thread-safe.
class SatelliteIndex {
 public:
  SatelliteIndex(const RasterSource& satellite, const RegisterOptions& options);
  ~SatelliteIndex();
  const RasterSource& raster() const { return satellite_; }
  DenseLevelCache& dense() { return dense_; }
  int MaxLevel() const;
  struct Level {
    int level = 0;
    double factor = 1;       // full-resolution pixels per level pixel
    cv::Rect region_full;    // satellite pixels covered
    FeatureSet features;     // positions in level pixels of the whole raster
    FeatureIndex index;
  };
  // region_full empty = whole raster.
  const Level& Get(int level, const cv::Rect& region_full);

 private:
  const RasterSource& satellite_;
  RegisterOptions options_;
  std::map<std::tuple<int, int, int, int, int>, std::unique_ptr<Level>> cache_;
  DenseLevelCache dense_;
};

// The whole registration. `query` is RGB or grey; `query_mask` 1 channel
// (255 valid; empty = all valid). Never throws for a registration that fails:
// the report says "rejected" and why. Throws std::invalid_argument for
// invalid options or hints.
RegistrationReport Register(const ImageU8& query, const ImageU8& query_mask,
                            const RasterSource& satellite, const RegistrationHints& hints,
                            const RegisterOptions& options,
                            const ProgressCallback& progress = nullptr,
                            SatelliteIndex* index = nullptr);

// The gate (exposed for tests): fills confidence, confidence_terms, status and reason.
void ApplyConfidenceGate(const RegisterOptions& options, const RegistrationHints& hints,
                         RegistrationReport* report);

}  // namespace geoalign
