#include "register/options_json.h"

namespace geoalign {

namespace {

Json FeatureOptionsToJson(const FeatureOptions& f) {
  return {{"type", FeatureTypeName(f.type)},
          {"keypoints_per_megapixel", f.keypoints_per_megapixel},
          {"max_keypoints", f.max_keypoints},
          {"grid_cell_px", f.grid_cell_px},
          {"sift_contrast_threshold", f.sift_contrast_threshold},
          {"tile_px", f.tile_px},
          {"num_threads", f.num_threads}};
}

Json DenseSearchOptionsToJson(const DenseSearchOptions& d) {
  return {{"rotation_step_deg", d.rotation_step_deg},
          {"scale_step", d.scale_step},
          {"template_px", d.template_px},
          {"max_megapixels", d.max_megapixels},
          {"tensor_sigma_px", d.tensor_sigma_px},
          {"peaks_per_hypothesis", d.peaks_per_hypothesis},
          {"candidates", d.candidates},
          {"coarse_to_fine", d.coarse_to_fine},
          {"coarse_min_footprint", d.coarse_min_footprint},
          {"fftw", d.fftw}};
}

Json FieldAlignOptionsToJson(const FieldAlignOptions& f) {
  return {{"huber", f.huber},
          {"max_iterations", f.max_iterations},
          {"max_samples", f.max_samples},
          {"min_coherence", f.min_coherence}};
}

// The search's fields, in the struct's order.
void SearchOptionsToJson(const RegisterOptions& o, Json* j) {
  Json& r = *j;
  r["search_knn"] = o.search_knn;
  r["clahe_clip_limit"] = o.clahe_clip_limit;
  r["clahe_tile_px"] = o.clahe_tile_px;
  r["search_query_px"] = o.search_query_px;
  r["search_max_megapixels"] = o.search_max_megapixels;
  r["min_search_footprint_px"] = o.min_search_footprint_px;
  r["min_search_query_px"] = o.min_search_query_px;
  r["min_search_features"] = o.min_search_features;
  r["min_scale"] = o.min_scale;
  r["max_scale"] = o.max_scale;
  r["min_footprint_px"] = o.min_footprint_px;
  r["rotation_steps"] = o.rotation_steps;
  r["rotation_sector_margin_deg"] = o.rotation_sector_margin_deg;
  r["hinted_sector_margin_deg"] = o.hinted_sector_margin_deg;
  r["search_vote_octaves"] = o.search_vote_octaves;
  r["search_vote_octaves_hinted"] = o.search_vote_octaves_hinted;
  r["vote_cell_px"] = o.vote_cell_px;
  r["vote_cell_query_fraction"] = o.vote_cell_query_fraction;
  r["min_peak_votes"] = o.min_peak_votes;
  r["search_max_peaks"] = o.search_max_peaks;
  r["ransac_threshold_px"] = o.ransac_threshold_px;
  r["ransac_max_trials"] = o.ransac_max_trials;
  r["search_ransac_max_trials"] = o.search_ransac_max_trials;
  r["early_exit_inlier_ratio"] = o.early_exit_inlier_ratio;
  r["early_exit_min_inliers"] = o.early_exit_min_inliers;
  r["verify_runner_up_ratio"] = o.verify_runner_up_ratio;
  r["max_verified"] = o.max_verified;
  r["clear_verified_inliers"] = o.clear_verified_inliers;
  r["clear_runner_up_ratio"] = o.clear_runner_up_ratio;
  r["max_scale_octaves_from_level"] = o.max_scale_octaves_from_level;
  r["max_footprint_over_raster"] = o.max_footprint_over_raster;
  r["scale_slack"] = o.scale_slack;
  r["hinted_scale_slack"] = o.hinted_scale_slack;
  r["prior_radius_slack"] = o.prior_radius_slack;
}

// The verification's, polish's, gate's and dense stage's fields, in the struct's order.
void FineOptionsToJson(const RegisterOptions& o, Json* j) {
  Json& r = *j;
  r["fine_max_px"] = o.fine_max_px;
  r["verify_tile_px"] = o.verify_tile_px;
  r["fine_threshold_px"] = o.fine_threshold_px;
  r["verify_rotation_tolerance_deg"] = o.verify_rotation_tolerance_deg;
  r["verify_margin_fraction"] = o.verify_margin_fraction;
  r["verify_margin_px"] = o.verify_margin_px;
  r["min_verify_matches"] = o.min_verify_matches;
  r["dense_score_max_px"] = o.dense_score_max_px;
  r["ceres_refine"] = o.ceres_refine;
  r["huber_px"] = o.huber_px;
  r["dense_refine"] = o.dense_refine;
  r["max_polish_shift_px"] = o.max_polish_shift_px;
  r["trusted_feature_inliers"] = o.trusted_feature_inliers;
  r["fields_dark_fraction"] = o.fields_dark_fraction;
  r["default_prior_radius_px"] = o.default_prior_radius_px;
  r["min_inliers"] = o.min_inliers;
  r["min_inlier_ratio"] = o.min_inlier_ratio;
  r["min_coverage"] = o.min_coverage;
  r["max_second_ratio"] = o.max_second_ratio;
  r["max_residual_px"] = o.max_residual_px;
  r["min_dense_score"] = o.min_dense_score;
  r["dense_floor"] = o.dense_floor;
  r["min_confidence"] = o.min_confidence;
  r["nfa_gate"] = o.nfa_gate;
  r["max_log10_nfa"] = o.max_log10_nfa;
  r["dense_search"] = o.dense_search;
  r["dense"] = DenseSearchOptionsToJson(o.dense);
  r["field_align"] = FieldAlignOptionsToJson(o.field_align);
  r["prior_scale_range"] = o.prior_scale_range;
  r["prior_heading_tolerance_deg"] = o.prior_heading_tolerance_deg;
  r["min_dense_significance"] = o.min_dense_significance;
  r["min_dense_agreement"] = o.min_dense_agreement;
  r["max_dense_second_ratio"] = o.max_dense_second_ratio;
  r["num_threads"] = o.num_threads;
  r["seed"] = o.seed;
}

}  // namespace

Json RegisterOptionsToJson(const RegisterOptions& o) {
  Json j = Json::object();
  j["features"] = FeatureOptionsToJson(o.features);
  j["matching"] = {
      {"ratio", o.matching.ratio}, {"mutual", o.matching.mutual}, {"knn", o.matching.knn}};
  SearchOptionsToJson(o, &j);
  FineOptionsToJson(o, &j);
  return j;
}

}  // namespace geoalign
