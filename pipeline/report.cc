#include "pipeline/report.h"

#include <algorithm>
#include <string_view>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "core/file_util.h"
#include "pipeline/html.h"

namespace geoalign {

namespace fs = std::filesystem;

Json RunReportToJson(const RunReport& report) {
  Json j;
  j["status"] = report.status;
  j["reason"] = report.reason;
  j["summary"] = report.summary;
  j["stages"] = report.stages;
  j["registration"] = report.registration.is_null() ? Json() : report.registration;
  j["warnings"] = report.warnings;
  Json figures = Json::array();
  for (const auto& f : report.figures) {
    if (!f.image.empty()) figures.push_back({{"file", f.name + ".jpg"}, {"caption", f.caption}});
  }
  j["figures"] = std::move(figures);
  if (!report.options.is_null()) j["options"] = report.options;
  return j;
}

namespace {

std::string Cell(const Json& v) {
  if (v.is_string()) return HtmlEscape(v.get<std::string>());
  if (v.is_number_float()) {
    char buf[64];
    std::snprintf(buf, sizeof(buf), "%.6g", v.get<double>());
    return buf;
  }
  if (v.is_null()) return "&mdash;";
  return HtmlEscape(v.dump());
}

std::string KeyValueTable(const Json& object) {
  std::string t = "<table>\n";
  for (const auto& [k, v] : object.items()) {
    std::string label = k;
    std::replace(label.begin(), label.end(), '_', ' ');
    t += "<tr><th>" + HtmlEscape(label) + "</th><td class=\"value\" data-key=\"" + HtmlEscape(k) +
         "\">" + Cell(v) + "</td></tr>\n";
  }
  return t + "</table>\n";
}

}  // namespace

std::string RunReportToHtml(const RunReport& report) {
  std::string body = "<h1>geoalign report</h1>\n";
  if (report.summary.contains("verdict") && report.summary["verdict"].is_string()) {
    body += "<p id=\"verdict\" class=\"verdict " + HtmlEscape(report.status) + "\"><b>" +
            HtmlEscape(report.summary["verdict"].get<std::string>()) + "</b></p>\n";
  }
  body += "<p>Status: <span id=\"status\" class=\"" + HtmlEscape(report.status) + "\">" +
          HtmlEscape(report.status) + "</span>";
  if (!report.reason.empty())
    body += " &mdash; <span id=\"reason\">" + HtmlEscape(report.reason) + "</span>";
  body += "</p>\n";
  if (report.status != "ok") {
    body +=
        "<p class=\"warn\">No georeference was written: the result was not trustworthy or a "
        "stage failed. The figures below show how far it got.</p>\n";
  }
  for (const auto& w : report.warnings)
    body += "<p class=\"warn\">Warning: " + HtmlEscape(w) + "</p>\n";
  body += "<h2>Summary</h2>\n" + KeyValueTable(report.summary);
  for (const auto& f : report.figures) {
    if (f.image.empty()) continue;
    body += "<figure><img alt=\"" + HtmlEscape(f.name) + "\" src=\"" + ImageDataUri(f.image, 1400) +
            "\"><figcaption>" + HtmlEscape(f.caption) + "</figcaption></figure>\n";
  }
  if (report.registration.is_object()) {
    body += "<h2>Registration</h2>\n";
    Json flat = Json::object();
    for (const auto& [k, v] : report.registration.items()) {
      if (!v.is_array() && !v.is_object()) flat[k] = v;
    }
    if (report.registration.contains("confidence_terms")) {
      for (const auto& [k, v] : report.registration["confidence_terms"].items())
        flat["gate: " + k] = v;
    }
    body += KeyValueTable(flat);
    if (report.registration.contains("hypotheses")) {
      body += "<h3>Hypotheses</h3>\n<table><tr><th>rotation (deg)</th><th>inliers</th></tr>\n";
      for (const auto& h : report.registration["hypotheses"]) {
        body += "<tr><td>" + Cell(h.value("rotation_deg", Json())) + "</td><td>" +
                Cell(h.value("num_inliers", Json())) + "</td></tr>\n";
      }
      body += "</table>\n";
    }
  }
  body +=
      "<h2>Stages</h2>\n<table><tr><th>stage</th><th>status</th><th>time "
      "(s)</th><th>figures</th></tr>\n";
  for (const auto& s : report.stages) {
    std::string figures;
    if (s.contains("figures") && s["figures"].is_object()) {
      for (const auto& [k, v] : s["figures"].items()) {
        if (!v.is_object() && !v.is_array()) figures += HtmlEscape(k) + ": " + Cell(v) + "<br>";
      }
    }
    body += "<tr><td>" + Cell(s.value("stage", Json())) + "</td><td>" +
            Cell(s.value("status", Json())) + "</td><td>" + Cell(s.value("time_s", Json())) +
            "</td><td>" + figures + "</td></tr>\n";
  }
  body += "</table>\n";
  return HtmlPage("geoalign report", body);
}

void WriteRunReport(const fs::path& dir, const RunReport& report) {
  for (const auto& f : report.figures) {
    if (f.image.empty()) continue;
    cv::Mat bgr = f.image;
    if (bgr.channels() == 4) cv::cvtColor(f.image, bgr, cv::COLOR_BGRA2BGR);
    std::vector<uint8_t> jpeg;
    if (!cv::imencode(".jpg", bgr, jpeg, {cv::IMWRITE_JPEG_QUALITY, 90})) {
      throw BadInput((dir / (f.name + ".jpg")).string(), "cannot encode the figure");
    }
    WriteFileAtomic(dir / (f.name + ".jpg"),
                    std::string_view(reinterpret_cast<const char*>(jpeg.data()), jpeg.size()));
  }
  WriteJsonFileAtomic(dir / "report.json", RunReportToJson(report));
  WriteFileAtomic(dir / "report.html", RunReportToHtml(report));
}

cv::Mat DrawMapFigure(const cv::Mat& satellite_crop, const Eigen::Vector2d& crop_origin,
                      const std::vector<Eigen::Vector2d>& footprint,
                      const std::vector<Eigen::Vector2d>& cameras,
                      const std::vector<double>& camera_radii_px) {
  cv::Mat img = satellite_crop.clone();
  if (img.channels() == 1) cv::cvtColor(img, img, cv::COLOR_GRAY2BGR);
  if (img.channels() == 4) cv::cvtColor(img, img, cv::COLOR_BGRA2BGR);
  const int thick = std::max(1, std::max(img.cols, img.rows) / 400);
  auto to_px = [&](const Eigen::Vector2d& p) {
    return cv::Point(cvRound(p.x() - crop_origin.x()), cvRound(p.y() - crop_origin.y()));
  };
  if (footprint.size() >= 3) {
    std::vector<cv::Point> poly;
    poly.reserve(footprint.size());
    for (const auto& p : footprint) poly.push_back(to_px(p));
    cv::polylines(img, poly, true, cv::Scalar(0, 255, 255), thick * 2, cv::LINE_AA);
  }
  for (size_t i = 0; i < cameras.size() && i < camera_radii_px.size(); ++i) {
    const int r = cvRound(camera_radii_px[i]);
    if (r > thick * 3) {
      cv::circle(img, to_px(cameras[i]), r, cv::Scalar(255, 160, 0), thick, cv::LINE_AA);
    }
  }
  for (const auto& c : cameras) {
    cv::circle(img, to_px(c), thick * 3, cv::Scalar(0, 0, 255), cv::FILLED, cv::LINE_AA);
    cv::circle(img, to_px(c), thick * 3, cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
  }
  return img;
}

}  // namespace geoalign
