#pragma once
// The options of registration (register.h) and of its stages, and the hints;
// each with `bool IsValid(std::string* error) const`. No OpenCV type: callers
// outside register/ include this through register.h. Their JSON:
// register/options_json.h.

#include <cstdint>
#include <optional>
#include <string>

#include <Eigen/Core>

#include "core/transforms.h"

namespace geoalign {

enum class FeatureType { kSift, kRootSift, kAkaze, kOrb };
// "sift", "rootsift", "akaze", "orb"; false when unknown.
bool ParseFeatureType(const std::string& name, FeatureType* type);
const char* FeatureTypeName(FeatureType type);
inline bool IsBinaryFeature(FeatureType t) {
  return t == FeatureType::kOrb || t == FeatureType::kAkaze;
}

// Local features (register/features.h).
struct FeatureOptions {
  FeatureType type = FeatureType::kRootSift;
  // Keypoints kept per million pixels of valid area, strongest per grid cell.
  double keypoints_per_megapixel = 4000;
  // An upper bound for one image (or one satellite level), whatever its area.
  int max_keypoints = 60000;
  int grid_cell_px = 48;
  // SIFT: contrast threshold (OpenCV default 0.04; lower finds more in flat areas).
  double sift_contrast_threshold = 0.03;
  // Tiles for parallel detection on big images.
  int tile_px = 1024;
  int num_threads = 0;

  bool IsValid(std::string* error) const;
};

// Matching of local features (register/features.h).
struct MatchOptions {
  double ratio = 0.85;  // Lowe's ratio test (<= 0 disables)
  bool mutual = true;   // the satellite point's nearest query point must be the same
  // > 0: instead, every query point's `knn` nearest satellite points, without
  // ratio or mutual test (for voting, where outliers are cheap).
  int knn = 0;

  bool IsValid(std::string* error) const;
};

// The dense stage's search (register/dense_search.h).
struct DenseSearchOptions {
  double rotation_step_deg = 10;  // the sweep, or around a heading hint
  double scale_step = 1.12;       // geometric step of the scale search
  // The query's inscribed disc spans at least this many level pixels at the
  // search level (and less than twice it).
  double template_px = 64;
  // The satellite level searched at most this large; a footprint whose disc
  // spans under template_px / 2 there is searched one level finer (4x).
  double max_megapixels = 0.35;
  double tensor_sigma_px = 1.5;  // the fields' smoothing at the search level
  int peaks_per_hypothesis = 2;
  // Distinct poses kept for refinement, plus the best of each octave of scale
  // that has none among them.
  int candidates = 12;
  // Coarse to fine: every other rotation and scale hypothesis searched first
  // at half the resolution (the query's disc spanning template_px / 2 level
  // pixels), its distinct candidates chosen as above; then the full grid's
  // hypotheses within one step of each (rotation and scale) at full
  // resolution; only for the scales of coarse_min_footprint below, the others
  // searched exhaustively. Off by default: with the small footprints
  // searched exhaustively (where the search's time goes: their level is the
  // finest) it saves nothing measurable on whole NAIP cross-year
  // registrations, and it changes one answer's refinement optimum
  // (docs/benchmarks.md). false: every hypothesis at full resolution. Sweeps
  // of fewer than 6 rotations or 3 coarse scales are always searched
  // exhaustively.
  bool coarse_to_fine = false;
  // Coarse to fine covers only the scales whose footprint (the query's
  // inscribed disc) spans at least this many x template_px satellite pixels;
  // smaller footprints are searched exhaustively: at half the resolution their
  // few satellite pixels lose the truth (on NAIP cross-year queries the coarse
  // pass missed footprints of 2.7-2.8 x template_px and kept every one of 3.3
  // and more; docs/benchmarks.md).
  double coarse_min_footprint = 4.0;
  // The correlations' FFTs by FFTW3 (estimated plans, once per size: measured
  // ones run no faster at these sizes and take 0.3 s to make); false:
  // OpenCV's dft. The same scores to rounding either way (docs/benchmarks.md).
  bool fftw = true;

  bool IsValid(std::string* error) const;
};

// Dense least squares of orientation fields (register/orientation_field.h).
struct FieldAlignOptions {
  double huber = 0.3;  // on the field difference (unit-disc vectors)
  int max_iterations = 40;
  int max_samples = 5000;      // template pixels used, the most coherent first
  double min_coherence = 0.2;  // template pixels below this are not samples

  bool IsValid(std::string* error) const;
};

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
  // A scale level is skipped when the query would cover fewer level pixels
  // than this (longer side), or when either side has fewer features than
  // min_search_features.
  double min_search_query_px = 48;
  int min_search_features = 8;
  // Scale range searched without a scale hint: satellite pixels per query pixel.
  double min_scale = 1.0 / 8.0;
  double max_scale = 8.0;
  // ... and down to the scale at which the query's longer side covers this
  // many satellite pixels, when that is lower (a large render of a small
  // flight over coarse imagery: 2000 px over 100 satellite px is 1/20). The
  // search's finest level needs min_search_query_px of them, so below ~64 there
  // is too little to match.
  double min_footprint_px = 96;
  // Rotation sectors (the rotation sweep): keypoint orientation differences are
  // split into this many overlapping sectors, each fitted separately;
  // 1 = all matches in one fit.
  int rotation_steps = 4;
  double rotation_sector_margin_deg = 15.0;
  // With a rotation hint, one sector: the hint's tolerance plus this margin.
  double hinted_sector_margin_deg = 25.0;
  // A match votes only when its keypoints' scale ratio is within this many
  // octaves of 1 (with a scale hint: search_vote_octaves_hinted).
  double search_vote_octaves = 1.0;
  double search_vote_octaves_hinted = 0.7;
  // Vote cells of the query centre's landing point: this many level pixels,
  // at least; or this share of the query's longer side (level pixels).
  double vote_cell_px = 12.0;
  double vote_cell_query_fraction = 0.1;
  // A vote peak (3x3x3 cells) is fitted when it holds this many votes; the
  // strongest search_max_peaks of each sector.
  int min_peak_votes = 4;
  int search_max_peaks = 6;
  // RANSAC inlier threshold at the search level (pixels) and trial budget
  // (verification; the search's peaks at most search_ransac_max_trials).
  double ransac_threshold_px = 3.0;
  int ransac_max_trials = 5000;
  int search_ransac_max_trials = 2000;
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
  // A scale is plausible within [min_scale, max_scale] widened by this factor
  // on both sides; with a scale hint, within its tolerance widened by
  // hinted_scale_slack.
  double scale_slack = 1.5;
  double hinted_scale_slack = 1.05;
  // An answer lies inside the prior window when its centre is within
  // prior_radius_slack x prior_radius_px (plus a few level pixels).
  double prior_radius_slack = 1.1;

  // Verification / refinement at full detail.
  int fine_max_px = 1024;  // the satellite crop's longer side at most
  // A crop (and the query warped onto it) over 1.5 x verify_tile_px a side is
  // detected in tiles of about this size, both cores on one image; smaller
  // ones are one tile.
  int verify_tile_px = 512;
  double fine_threshold_px = 2.0;  // inlier threshold, crop pixels
  // A search candidate is verified within its rotation +- this (degrees).
  double verify_rotation_tolerance_deg = 0.5;
  // The satellite crop around the footprint: this share of the footprint's
  // longer side, plus the search radius, plus verify_margin_px.
  double verify_margin_fraction = 0.08;
  double verify_margin_px = 8;
  // Fewer guided matches (or features on either side) than this: no answer.
  int min_verify_matches = 6;
  // The dense agreement of the verification is measured at most this large
  // (the crop's longer side, pixels).
  int dense_score_max_px = 800;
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
  // A-contrario gate (Moisan & Stival 2004; AC-RANSAC as in OpenMVG): the
  // answer's number of false alarms, the expected number of consensus sets at
  // least this good among everything the search tried (scales x sectors x
  // vote cells x verified candidates) if the query showed another place
  // (register/gate.h Log10Nfa), must be under 10^max_log10_nfa. -3: at most
  // one such chance answer in a thousand queries of unrelated places; lower
  // refuses genuine cross-source answers (a dozen inliers), higher lets
  // repetitive fields through. The dense stage's is the same from its
  // significance (a z-score of the field correlation) and the cells it
  // correlated. nfa_gate false: computed and reported, not judged.
  bool nfa_gate = true;
  double max_log10_nfa = -3.0;

  // The dense stage (register/dense_search.h): when the features give no
  // answer that passes the gate, orientation-field correlation over rotation x
  // scale x translation, then dense refinement (Ceres) of the strongest
  // distinct poses. Its own gate: the field agreement of the answer, and its
  // margin over the second distinct pose.
  bool dense_search = true;
  DenseSearchOptions dense;
  // The dense refinement (the polish, and the dense stage's poses).
  FieldAlignOptions field_align;
  // With a full prior and no scale hint, the dense stage searches the prior's
  // scale within this factor either way; and its heading within at least
  // prior_heading_tolerance_deg.
  double prior_scale_range = 1.25;
  double prior_heading_tolerance_deg = 10.0;
  double min_dense_significance = 7.0;  // DenseRefinement::significance; 0.5 at this
  // The dense answer's field agreement (DenseRefinement::agreement); 0.5 at
  // this. The significance grows with the samples, so a large template at a
  // wrong scale reaches it on a faint agreement (a 9-photo 40 m flight
  // searched at 4x its scale: 0.07-0.11 at z 5.8-8.4, once accepted). On the
  // bench, impostors' dense poses score up to 0.18 and genuine answers 0.38
  // and more.
  double min_dense_agreement = 0.25;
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

}  // namespace geoalign
