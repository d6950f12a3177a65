#include "register/options.h"

#include <cmath>

namespace geoalign {

namespace {

// Sets *error (prefixed) and returns false.
bool Fail(std::string* error, const std::string& prefix, const std::string& e) {
  *error = prefix + e;
  return false;
}

}  // namespace

bool FeatureOptions::IsValid(std::string* error) const {
  const std::string p = "features: ";
  if (keypoints_per_megapixel <= 0 || max_keypoints < 10) {
    return Fail(error, p, "keypoints_per_megapixel must be > 0 and max_keypoints >= 10");
  }
  if (grid_cell_px < 8) return Fail(error, p, "grid_cell_px must be >= 8");
  if (!(sift_contrast_threshold > 0)) return Fail(error, p, "sift_contrast_threshold must be > 0");
  if (tile_px < 1) return Fail(error, p, "tile_px must be >= 1");
  return true;
}

bool MatchOptions::IsValid(std::string* error) const {
  if (ratio > 1) return Fail(error, "matching: ", "ratio must be <= 1");
  if (knn < 0) return Fail(error, "matching: ", "knn must be >= 0");
  return true;
}

bool DenseSearchOptions::IsValid(std::string* error) const {
  const std::string p = "dense search: ";
  if (!(rotation_step_deg > 0 && rotation_step_deg <= 90))
    return Fail(error, p, "rotation_step_deg must be in (0, 90]");
  if (!(scale_step > 1.0 && scale_step <= 2.0))
    return Fail(error, p, "scale_step must be in (1, 2]");
  if (!(template_px >= 16 && template_px <= 512))
    return Fail(error, p, "template_px must be in [16, 512]");
  if (!(max_megapixels > 0)) return Fail(error, p, "max_megapixels must be > 0");
  if (!(tensor_sigma_px >= 0)) return Fail(error, p, "tensor_sigma_px must be >= 0");
  if (!(coarse_min_footprint >= 0)) return Fail(error, p, "coarse_min_footprint must be >= 0");
  if (peaks_per_hypothesis < 1 || candidates < 1) {
    return Fail(error, p, "peaks_per_hypothesis and candidates must be >= 1");
  }
  return true;
}

bool FieldAlignOptions::IsValid(std::string* error) const {
  const std::string p = "field_align: ";
  if (!(huber > 0)) return Fail(error, p, "huber must be > 0");
  if (max_iterations < 1) return Fail(error, p, "max_iterations must be >= 1");
  if (max_samples < 10) return Fail(error, p, "max_samples must be >= 10");
  if (!(min_coherence >= 0 && min_coherence < 1))
    return Fail(error, p, "min_coherence must be in [0, 1)");
  return true;
}

namespace {

// The search's options (RegisterOptions::IsValid, first part).
bool SearchOptionsValid(const RegisterOptions& o, std::string* error) {
  auto fail = [&](const std::string& e) { return Fail(error, "", e); };
  if (o.search_knn < 0) return fail("search_knn must be >= 0");
  if (!(o.clahe_clip_limit > 0) || o.clahe_tile_px < 1)
    return fail("need clahe_clip_limit > 0 and clahe_tile_px >= 1");
  if (o.search_query_px < 64) return fail("search_query_px must be >= 64");
  if (!(o.search_max_megapixels > 0)) return fail("search_max_megapixels must be > 0");
  if (!(o.min_search_footprint_px >= 0)) return fail("min_search_footprint_px must be >= 0");
  if (!(o.min_search_query_px >= 1)) return fail("min_search_query_px must be >= 1");
  if (o.min_search_features < 2) return fail("min_search_features must be >= 2");
  if (!(o.min_scale > 0) || !(o.max_scale >= o.min_scale))
    return fail("need 0 < min_scale <= max_scale");
  if (!(o.min_footprint_px >= 16)) return fail("min_footprint_px must be >= 16");
  if (o.rotation_steps < 1 || o.rotation_steps > 72)
    return fail("rotation_steps must be in [1, 72]");
  if (!(o.rotation_sector_margin_deg >= 0)) return fail("rotation_sector_margin_deg must be >= 0");
  if (!(o.hinted_sector_margin_deg >= 0)) return fail("hinted_sector_margin_deg must be >= 0");
  if (!(o.search_vote_octaves > 0) || !(o.search_vote_octaves_hinted > 0)) {
    return fail("search_vote_octaves and search_vote_octaves_hinted must be > 0");
  }
  if (!(o.vote_cell_px > 0) || !(o.vote_cell_query_fraction >= 0)) {
    return fail("need vote_cell_px > 0 and vote_cell_query_fraction >= 0");
  }
  if (o.min_peak_votes < 1 || o.search_max_peaks < 1)
    return fail("min_peak_votes and search_max_peaks must be >= 1");
  if (!(o.ransac_threshold_px > 0) || !(o.fine_threshold_px > 0))
    return fail("RANSAC thresholds must be > 0");
  if (o.ransac_max_trials < 10) return fail("ransac_max_trials must be >= 10");
  if (o.search_ransac_max_trials < 10) return fail("search_ransac_max_trials must be >= 10");
  if (!(o.early_exit_inlier_ratio >= 0) || o.early_exit_min_inliers < 0) {
    return fail("early_exit_inlier_ratio and early_exit_min_inliers must be >= 0");
  }
  if (!(o.max_scale_octaves_from_level > 0))
    return fail("max_scale_octaves_from_level must be > 0");
  if (!(o.max_footprint_over_raster > 0)) return fail("max_footprint_over_raster must be > 0");
  if (!(o.scale_slack >= 1) || !(o.hinted_scale_slack >= 1))
    return fail("scale_slack and hinted_scale_slack must be >= 1");
  if (!(o.prior_radius_slack >= 1)) return fail("prior_radius_slack must be >= 1");
  return true;
}

// The verification's and the gate's options (RegisterOptions::IsValid, second part).
bool VerifyOptionsValid(const RegisterOptions& o, std::string* error) {
  auto fail = [&](const std::string& e) { return Fail(error, "", e); };
  if (o.fine_max_px < 128) return fail("fine_max_px must be >= 128");
  if (o.verify_tile_px < 256) return fail("verify_tile_px must be >= 256");
  if (!(o.verify_rotation_tolerance_deg >= 0))
    return fail("verify_rotation_tolerance_deg must be >= 0");
  if (!(o.verify_margin_fraction >= 0) || !(o.verify_margin_px >= 0)) {
    return fail("verify_margin_fraction and verify_margin_px must be >= 0");
  }
  if (o.min_verify_matches < 3) return fail("min_verify_matches must be >= 3");
  if (o.dense_score_max_px < 16) return fail("dense_score_max_px must be >= 16");
  if (!(o.huber_px > 0)) return fail("huber_px must be > 0");
  if (o.min_inliers < 3) return fail("min_inliers must be >= 3");
  if (o.min_inlier_ratio < 0 || o.min_inlier_ratio >= 1)
    return fail("min_inlier_ratio must be in [0, 1)");
  if (o.min_coverage < 0 || o.min_coverage >= 1) return fail("min_coverage must be in [0, 1)");
  if (!(o.max_second_ratio > 0 && o.max_second_ratio < 1))
    return fail("max_second_ratio must be in (0, 1)");
  if (!(o.max_residual_px > 0)) return fail("max_residual_px must be > 0");
  if (!(o.min_dense_score >= 0 && o.min_dense_score < 1))
    return fail("min_dense_score must be in [0, 1)");
  if (!(o.dense_floor > 0 && o.dense_floor <= 1)) return fail("dense_floor must be in (0, 1]");
  if (o.max_verified < 1) return fail("max_verified must be >= 1");
  if (o.clear_verified_inliers < o.min_inliers)
    return fail("clear_verified_inliers must be >= min_inliers");
  if (!(o.clear_runner_up_ratio >= 0 && o.clear_runner_up_ratio <= 1)) {
    return fail("clear_runner_up_ratio must be in [0, 1]");
  }
  if (!(o.verify_runner_up_ratio >= 0 && o.verify_runner_up_ratio <= 1)) {
    return fail("verify_runner_up_ratio must be in [0, 1]");
  }
  if (o.min_confidence < 0 || o.min_confidence > 1) return fail("min_confidence must be in [0, 1]");
  if (!std::isfinite(o.max_log10_nfa) || o.max_log10_nfa > 2)
    return fail("max_log10_nfa must be a finite number <= 2");
  if (!(o.default_prior_radius_px > 0)) return fail("default_prior_radius_px must be > 0");
  return true;
}

// The dense stage's and the polish's options (RegisterOptions::IsValid, third part).
bool DenseOptionsValid(const RegisterOptions& o, std::string* error) {
  auto fail = [&](const std::string& e) { return Fail(error, "", e); };
  if (o.dense_search && !o.dense.IsValid(error)) return false;
  if (!o.field_align.IsValid(error)) return false;
  if (!(o.prior_scale_range >= 1)) return fail("prior_scale_range must be >= 1");
  if (!(o.prior_heading_tolerance_deg >= 0))
    return fail("prior_heading_tolerance_deg must be >= 0");
  if (!(o.min_dense_significance > 0)) return fail("min_dense_significance must be > 0");
  if (!(o.min_dense_agreement >= 0 && o.min_dense_agreement < 1))
    return fail("min_dense_agreement must be in [0, 1)");
  if (!(o.max_polish_shift_px > 0)) return fail("max_polish_shift_px must be > 0");
  if (!(o.fields_dark_fraction >= 0 && o.fields_dark_fraction < 0.9)) {
    return fail("fields_dark_fraction must be in [0, 0.9)");
  }
  if (o.trusted_feature_inliers < o.min_inliers)
    return fail("trusted_feature_inliers must be >= min_inliers");
  if (!(o.max_dense_second_ratio > 0 && o.max_dense_second_ratio < 1)) {
    return fail("max_dense_second_ratio must be in (0, 1)");
  }
  return true;
}

}  // namespace

bool RegisterOptions::IsValid(std::string* error) const {
  return features.IsValid(error) && matching.IsValid(error) && SearchOptionsValid(*this, error) &&
         VerifyOptionsValid(*this, error) && DenseOptionsValid(*this, error);
}

bool RegistrationHints::IsValid(std::string* error) const {
  auto fail = [&](const std::string& e) { return Fail(error, "", e); };
  if (scale && !(*scale > 0 && std::isfinite(*scale))) return fail("scale hint must be > 0");
  if (!(scale_tolerance >= 0 && scale_tolerance < 1))
    return fail("scale_tolerance must be in [0, 1)");
  if (rotation_deg && !std::isfinite(*rotation_deg)) return fail("rotation hint must be finite");
  if (!(rotation_tolerance_deg >= 0 && rotation_tolerance_deg <= 180)) {
    return fail("rotation_tolerance_deg must be in [0, 180]");
  }
  if (prior_center_px && !(prior_radius_px > 0)) return fail("a prior centre needs a radius > 0");
  if (prior_radius_px < 0) return fail("prior_radius_px must be >= 0");
  return true;
}

}  // namespace geoalign
