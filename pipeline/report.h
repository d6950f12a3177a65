#pragma once
// report.json and report.html of a run (contract.md): every stage's figures
// and timings, and pictures a person can read offline (the render overlaid
// on the satellite image, the inliers, the footprint and cameras on the map).

#include <filesystem>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "core/json_io.h"

namespace geoalign {

struct ReportFigure {
  std::string name;  // file stem when saved, e.g. "overlay"
  std::string caption;
  cv::Mat image;  // BGR or BGRA
};

struct RunReport {
  std::string status = "failed";  // "ok" | "rejected" | "failed"
  std::string reason;
  Json summary = Json::object();  // the headline figures (also used by batch)
  Json stages = Json::array();    // [{stage, status, time_s, figures}]
  Json registration;              // register.json, when there is one
  std::vector<std::string> warnings;
  std::vector<ReportFigure> figures;
  Json options;  // the run's effective options, by stage
};

Json RunReportToJson(const RunReport& report);
std::string RunReportToHtml(const RunReport& report);

// Writes DIR/report.json, DIR/report.html (pictures inlined) and each figure
// as DIR/<name>.jpg (batch's summary shows DIR/overlay.jpg), all atomically.
void WriteRunReport(const std::filesystem::path& dir, const RunReport& report);

// The map figure: a satellite crop (BGR) whose pixel (0,0) is satellite pixel
// `crop_origin`, with the footprint polygon and camera positions (satellite
// pixels) drawn on it.
cv::Mat DrawMapFigure(const cv::Mat& satellite_crop, const Eigen::Vector2d& crop_origin,
                      const std::vector<Eigen::Vector2d>& footprint,
                      const std::vector<Eigen::Vector2d>& cameras,
                      const std::vector<double>& camera_radii_px = {});

}  // namespace geoalign
