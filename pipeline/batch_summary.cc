// summary.html: the flights' footprints on an overview of the satellite
// image, and the table of their results.
#include <sys/stat.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/file_util.h"
#include "core/format.h"
#include "georef/raster.h"
#include "pipeline/batch.h"
#include "pipeline/html.h"

namespace geoalign {

namespace fs = std::filesystem;

namespace {

const char kOverviewJpg[] = "summary-satellite.jpg";
const char kOverviewJson[] = "summary-satellite.json";

// What the cached overview was made from: the raster's path, size and time.
std::string RasterKey(const std::string& raster) {
  std::error_code ec;
  const fs::path abs = fs::weakly_canonical(fs::absolute(raster), ec);
  struct stat st {};
  if (::stat(raster.c_str(), &st) != 0) return "";
  return (ec ? raster : abs.string()) + " " + std::to_string(st.st_size) + " " +
         std::to_string(st.st_mtim.tv_sec) + "." + std::to_string(st.st_mtim.tv_nsec);
}

// The raster downsampled to at most max_side pixels, as BGR.
cv::Mat ReadOverview(const GeoRaster& raster, int max_side) {
  const int w = raster.Width(), h = raster.Height();
  const double f = std::min(1.0, static_cast<double>(max_side) / std::max(w, h));
  const int ow = std::max(1, static_cast<int>(std::lround(w * f)));
  const int oh = std::max(1, static_cast<int>(std::lround(h * f)));
  const RasterWindow win = raster.Read(0, 0, w, h, ow, oh);
  cv::Mat src(win.image.height, win.image.width, win.image.channels == 1 ? CV_8UC1 : CV_8UC3,
              const_cast<uint8_t*>(win.image.data.data()));
  cv::Mat bgr;
  cv::cvtColor(src, bgr, win.image.channels == 1 ? cv::COLOR_GRAY2BGR : cv::COLOR_RGB2BGR);
  return bgr;
}

// OUT/summary-satellite.jpg, made again only when the raster changed; its size.
cv::Size WriteOverview(const fs::path& out_dir, const GeoRaster& raster, int max_side) {
  const std::string key = RasterKey(raster.path()) + " " + std::to_string(max_side);
  std::error_code ec;
  if (fs::exists(out_dir / kOverviewJpg, ec) && fs::exists(out_dir / kOverviewJson, ec)) {
    try {
      const Json j = ReadJsonFile(out_dir / kOverviewJson);
      if (j.value("source", "") == key)
        return {j.at("width").get<int>(), j.at("height").get<int>()};
    } catch (const std::exception&) {  // torn or foreign: made again
    }
  }
  const cv::Mat bgr = ReadOverview(raster, max_side);
  std::vector<uchar> jpg;
  cv::imencode(".jpg", bgr, jpg, {cv::IMWRITE_JPEG_QUALITY, 85});
  WriteFileAtomic(out_dir / kOverviewJpg,
                  std::string_view(reinterpret_cast<const char*>(jpg.data()), jpg.size()));
  WriteJsonFileAtomic(out_dir / kOverviewJson,
                      {{"source", key}, {"width", bgr.cols}, {"height", bgr.rows}});
  return bgr.size();
}

// The flight's outputs/footprint.geojson ring in the raster's pixels (corner
// convention: pixel i spans [i, i + 1]); empty when there is none.
std::vector<Eigen::Vector2d> FootprintPixels(const fs::path& workspace, const GeoRaster& raster) {
  std::vector<Eigen::Vector2d> ring;
  const fs::path path = workspace / "outputs" / "footprint.geojson";
  std::error_code ec;
  if (workspace.empty() || !fs::exists(path, ec)) return ring;
  try {
    const Json j = ReadJsonFile(path);
    for (const Json& c : j.at("features").at(0).at("geometry").at("coordinates").at(0)) {
      const LatLon ll{c.at(1).get<double>(), c.at(0).get<double>()};
      ring.push_back(raster.PixelFromCrs(raster.CrsFromWgs84(ll)) + Eigen::Vector2d(0.5, 0.5));
    }
    if (ring.size() > 1 && ring.front() == ring.back()) ring.pop_back();  // closed ring
  } catch (const std::exception&) {
    ring.clear();  // unreadable: not drawn
  }
  return ring.size() >= 3 ? ring : std::vector<Eigen::Vector2d>{};
}

const char* StatusColour(const std::string& status) {
  if (status == "ok") return "#1a7f37";
  if (status == "rejected") return "#b35900";
  return "#c62828";
}

std::string Figure(const Json& figures, const char* key, int digits, const char* unit) {
  const auto it = figures.find(key);
  if (it == figures.end() || !it->is_number()) return "&mdash;";
  return FormatFixed(it->get<double>(), digits) + unit;
}

std::string Photos(const Json& figures) {
  const auto geo = figures.find("photos_georeferenced");
  if (geo == figures.end() || !geo->is_number()) return "&mdash;";
  const auto found = figures.find("photos_found");
  return std::to_string(geo->get<int>()) + (found != figures.end() && found->is_number()
                                                ? " / " + std::to_string(found->get<int>())
                                                : std::string());
}

std::string ReportLink(const FlightResult& f, const std::string& text) {
  return "<a href=\"" + HtmlEscape(f.flight.name) + "/outputs/report.html\">" + text + "</a>";
}

// One flight's footprint as an SVG polygon (overview pixels) linked to its
// report, with its name at the centre.
std::string FootprintSvg(const FlightResult& f, const std::vector<Eigen::Vector2d>& ring,
                         double scale) {
  std::string points;
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (const auto& p : ring) {
    const Eigen::Vector2d q = p * scale;
    points += FormatFixed(q.x(), 1) + "," + FormatFixed(q.y(), 1) + " ";
    mean += q / static_cast<double>(ring.size());
  }
  const std::string colour = StatusColour(f.status);
  const std::string name = HtmlEscape(f.flight.name), status = HtmlEscape(f.status);
  return "<a href=\"" + name + "/outputs/report.html\"><polygon class=\"footprint " + status +
         "\" data-flight=\"" + name + "\" points=\"" + points + "\" fill=\"" + colour +
         "\" fill-opacity=\"0.3\" stroke=\"" + colour + "\" stroke-width=\"2\"><title>" + name +
         ": " + status + "</title></polygon><text x=\"" + FormatFixed(mean.x(), 1) + "\" y=\"" +
         FormatFixed(mean.y(), 1) +
         "\" text-anchor=\"middle\" font-size=\"14\" fill=\"#fff\" stroke=\"#000\" "
         "stroke-width=\"0.5\">" +
         name + "</text></a>\n";
}

// The overview with each footprint as a polygon linked to its report, and
// the flights that have none listed under it.
std::string MapHtml(const BatchReport& report, const BatchSummaryMap& map) {
  if (!map.error.empty()) {
    return "<p class=\"warn\">No map of the footprints: " + HtmlEscape(map.error) + "</p>\n";
  }
  if (map.image.empty()) return "";
  std::string svg, missing;
  int drawn = 0;
  for (size_t i = 0; i < report.flights.size(); ++i) {
    const FlightResult& f = report.flights[i];
    const std::vector<Eigen::Vector2d>& ring =
        i < map.footprints.size() ? map.footprints[i] : std::vector<Eigen::Vector2d>{};
    if (ring.empty()) {
      missing += "<li>" + HtmlEscape(f.flight.name) + ": <span class=\"" + HtmlEscape(f.status) +
                 "\">" + HtmlEscape(f.status) + "</span>" +
                 (f.reason.empty() ? "" : " (" + HtmlEscape(f.reason) + ")") + "</li>\n";
      continue;
    }
    svg += FootprintSvg(f, ring, map.scale);
    ++drawn;
  }
  const std::string w = std::to_string(map.width), h = std::to_string(map.height);
  std::string html = "<h2>Footprints on the satellite image</h2>\n<p>" + std::to_string(drawn) +
                     " footprint" + (drawn == 1 ? "" : "s") +
                     " on the satellite image (each links to its flight's report).</p>\n"
                     "<div id=\"map\" style=\"position:relative;display:inline-block;"
                     "max-width:100%\"><img id=\"overview\" alt=\"satellite overview\" src=\"" +
                     HtmlEscape(map.image) + "\" width=\"" + w + "\" height=\"" + h +
                     "\" style=\"display:block;max-width:100%;height:auto\">"
                     "<svg viewBox=\"0 0 " +
                     w + " " + h +
                     "\" preserveAspectRatio=\"none\" style=\"position:absolute;left:0;top:0;"
                     "width:100%;height:100%\">\n" +
                     svg + "</svg></div>\n";
  if (!missing.empty())
    html += "<p>Not on the map (no footprint):</p>\n<ul>\n" + missing + "</ul>\n";
  return html;
}

}  // namespace

BatchSummaryMap MakeBatchSummaryMap(const fs::path& out_dir, const BatchReport& report,
                                    int max_side) {
  BatchSummaryMap map;
  if (report.satellite.empty()) return map;
  try {
    const auto raster = GeoRaster::Open(report.satellite);
    const cv::Size size = WriteOverview(out_dir, *raster, max_side);
    map.image = kOverviewJpg;
    map.width = size.width;
    map.height = size.height;
    map.scale = static_cast<double>(size.width) / raster->Width();
    for (const FlightResult& f : report.flights) {
      map.footprints.push_back(f.status == "ok" ? FootprintPixels(f.workspace, *raster)
                                                : std::vector<Eigen::Vector2d>{});
    }
  } catch (const std::exception& e) {
    map = BatchSummaryMap{};
    map.error = e.what();
  }
  return map;
}

std::string BatchSummaryHtml(const BatchReport& report, const BatchSummaryMap& map) {
  int ok = 0;
  for (const auto& f : report.flights) ok += f.status == "ok";
  std::string body =
      "<h1>geoalign batch summary</h1>\n<p>" + std::to_string(ok) + " of " +
      std::to_string(report.flights.size()) + " flights georeferenced" +
      (report.engine == "slurm" ? " on Slurm (array job " + HtmlEscape(report.array_job_id) + ")"
                                : std::string()) +
      ".</p>\n";
  body += MapHtml(report, map);
  body +=
      "<h2>Flights</h2>\n<table><tr><th>flight</th><th>status</th><th>exit code</th>"
      "<th>photos georeferenced / found</th><th>error estimate (camera sigma, median)</th>"
      "<th>time</th><th>figures</th><th>reason</th><th>overlay</th></tr>\n";
  for (const auto& f : report.flights) {
    std::string figures;
    for (const auto& [k, v] : f.figures.items()) {
      figures += HtmlEscape(k) + ": " +
                 HtmlEscape(v.is_string() ? v.get<std::string>() : v.dump()) + "<br>";
    }
    const std::string thumb =  // none for a flight that was not runnable (no workspace)
        f.workspace.empty()
            ? std::string()
            : ImageFileDataUri((f.workspace / "outputs" / "overlay.jpg").string(), 240);
    body += "<tr><td>" + ReportLink(f, HtmlEscape(f.flight.name)) + "</td><td class=\"" +
            HtmlEscape(f.status) + "\">" + HtmlEscape(f.status) +
            (f.skipped ? " (earlier batch)" : "") +
            (f.job_id.empty() ? "" : "<br>job " + HtmlEscape(f.job_id)) + "</td><td>" +
            std::to_string(f.exit_code) + "</td><td>" + Photos(f.figures) + "</td><td>" +
            Figure(f.figures, "camera_sigma_median_m", 2, " m") + "</td><td>" +
            FormatFixed(f.time_s, 0) + " s</td><td>" + figures + "</td><td>" +
            HtmlEscape(f.reason) + "</td><td>" +
            (thumb.empty() ? std::string("&mdash;")
                           : "<img alt=\"overlay " + HtmlEscape(f.flight.name) + "\" src=\"" +
                                 thumb + "\">") +
            "</td></tr>\n";
  }
  body += "</table>\n";
  return HtmlPage("geoalign batch summary", body);
}

void WriteBatchSummary(const fs::path& out_dir, const BatchReport& report) {
  WriteJsonFileAtomic(out_dir / "summary.json", BatchSummaryJson(report));
  WriteFileAtomic(out_dir / "summary.html",
                  BatchSummaryHtml(report, MakeBatchSummaryMap(out_dir, report)));
}

}  // namespace geoalign
