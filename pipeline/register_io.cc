#include "pipeline/register_io.h"

#include <cmath>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "core/file_util.h"
#include "register/options_json.h"
#include "register/overlay.h"

namespace geoalign {

std::filesystem::path OverlayPathFor(const std::filesystem::path& reg_json) {
  std::filesystem::path p = reg_json;
  p.replace_extension(".overlay.jpg");
  return p;
}

namespace {
Json SimJson(const Sim2& s) { return JsonFromMatrix(s.ToMatrix2x3()); }
}  // namespace

Json RegistrationReportToJson(const RegistrationReport& r, const GeoRaster& satellite) {
  Json j;
  const bool ok = r.ok();
  j["status"] = r.status;
  j["reason"] = r.reason;
  j["satellite_from_query"] = ok ? SimJson(r.satellite_from_query) : Json(nullptr);
  j["scale"] = r.scale;
  j["rotation_deg"] = r.rotation_deg;
  j["num_matches"] = r.num_matches;
  j["num_inliers"] = r.num_inliers;
  j["inlier_ratio"] = r.inlier_ratio;
  j["confidence"] = r.confidence;
  j["residual_px"] = r.residual_px;
  if (ok) {
    const Eigen::Vector2d crs = satellite.CrsFromPixel(r.center_px);
    const LatLon ll = satellite.Wgs84FromPixel(r.center_px);
    j["center"] = {{"x", r.center_px.x()},    {"y", r.center_px.y()}, {"lat", ll.lat},
                   {"lon", ll.lon},           {"crs_x", crs.x()},     {"crs_y", crs.y()},
                   {"epsg", satellite.Epsg()}};
  } else {
    j["center"] = nullptr;
  }
  Json hyps = Json::array();
  for (const RegistrationHypothesis& h : r.hypotheses) {
    hyps.push_back({{"rotation_deg", h.rotation_deg},
                    {"num_inliers", h.num_inliers},
                    {"stage", h.stage},
                    {"sector_deg", h.sector_deg},
                    {"scale_hypothesis", h.scale_hypothesis},
                    {"scale", h.scale},
                    {"num_matches", h.num_matches},
                    {"verified", h.verified},
                    {"verified_inliers", h.verified_inliers},
                    {"dense_score", h.dense_score},
                    {"significance", h.significance}});
  }
  j["hypotheses"] = hyps;
  j["time_s"] = r.time_s;
  // Diagnostics beyond the contract.
  j["yaw_deg"] = ok ? Json(WrapDegrees360(-r.rotation_deg)) : Json(nullptr);
  j["mode"] = r.mode;
  j["method"] = r.method;
  j["field_agreement"] = r.field_agreement;
  j["coverage"] = r.coverage;
  j["second_best_ratio"] = r.second_best_ratio;
  j["log10_nfa"] = std::isfinite(r.log10_nfa) ? Json(r.log10_nfa) : Json(nullptr);
  if (ok && r.uncertainty.valid) {
    j["uncertainty"] = {{"center_sigma_px", r.uncertainty.center_sigma_px},
                        {"scale_sigma_rel", r.uncertainty.scale_sigma_rel},
                        {"rotation_sigma_deg", r.uncertainty.rotation_sigma_deg},
                        {"method", r.uncertainty.method}};
  } else {
    j["uncertainty"] = nullptr;
  }
  j["dense_refined"] = r.dense_refined;
  Json terms = Json::object();
  for (const auto& [k, v] : r.confidence_terms) terms[k] = v;
  j["confidence_terms"] = terms;
  if (!ok && r.num_inliers > 0)
    j["best_rejected_satellite_from_query"] = SimJson(r.satellite_from_query);
  Json timings = Json::object();
  for (const auto& [k, v] : r.timings_s) timings[k] = v;
  j["timings_s"] = timings;
  j["satellite"] = {{"path", satellite.path()},
                    {"width", satellite.Width()},
                    {"height", satellite.Height()},
                    {"epsg", satellite.Epsg()}};
  return j;
}

Json RegisterOptionsJson(const RegisterOptions& options) {
  Json j = {{"feature", FeatureTypeName(options.features.type)},
            {"rotation_steps", options.rotation_steps},
            {"dense_refine", options.dense_refine},
            {"dense_search", options.dense_search},
            {"min_confidence", options.min_confidence}};
  const Json all = RegisterOptionsToJson(options);
  for (const auto& [key, value] : all.items()) {
    if (!j.contains(key)) j[key] = value;
  }
  return j;
}

bool WriteRegistrationOverlay(const std::filesystem::path& path, const ImageU8& query,
                              const ImageU8& query_mask, const RasterSource& satellite,
                              const RegistrationReport& report) {
  if (report.num_inliers <= 0) return false;
  const ImageU8 rgb = RenderRegistrationOverlay(
      query, query_mask, satellite, report.satellite_from_query, report.inliers, report.ok());
  if (rgb.empty() || rgb.channels != 3) return false;
  const cv::Mat wrapped(rgb.height, rgb.width, CV_8UC3, const_cast<uint8_t*>(rgb.data.data()));
  cv::Mat img;
  cv::cvtColor(wrapped, img, cv::COLOR_RGB2BGR);
  if (!path.parent_path().empty()) std::filesystem::create_directories(path.parent_path());
  std::vector<uint8_t> jpeg;
  if (!cv::imencode(".jpg", img, jpeg, {cv::IMWRITE_JPEG_QUALITY, 90})) {
    throw BadInput(path.string(), "cannot encode the overlay image");
  }
  WriteFileAtomic(path, std::string_view(reinterpret_cast<const char*>(jpeg.data()), jpeg.size()));
  return true;
}

Json IndexCacheReportToJson(const IndexCacheReport& r) {
  Json j = {{"enabled", r.enabled},
            {"dir", r.dir},
            {"key", r.key},
            {"hits", r.hits},
            {"built", r.built},
            {"rebuilt", r.rebuilt},
            {"write_failures", r.write_failures},
            {"build_s", r.build_s},
            {"load_s", r.load_s},
            {"bytes_read", r.bytes_read},
            {"bytes_written", r.bytes_written},
            {"problems", r.problems}};
  if (!r.enabled) j["reason"] = r.reason;
  return j;
}

}  // namespace geoalign
