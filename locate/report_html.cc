// LocateReportHtml (locate/locate_io.h): a small self-contained page.
#include <cstdio>
#include <sstream>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/html_text.h"
#include "locate/locate_io.h"

namespace geoalign {
namespace {

// "data:image/jpeg;base64,..." of an RGB image; empty for an empty one.
std::string JpegDataUri(const ImageU8& rgb) {
  if (rgb.empty() || rgb.channels != 3) return "";
  const cv::Mat view(rgb.height, rgb.width, CV_8UC3, const_cast<uint8_t*>(rgb.data.data()));
  cv::Mat bgr;
  cv::cvtColor(view, bgr, cv::COLOR_RGB2BGR);
  std::vector<uchar> buf;
  cv::imencode(".jpg", bgr, buf, {cv::IMWRITE_JPEG_QUALITY, 85});
  return "data:image/jpeg;base64," +
         Base64Encode(std::string_view(reinterpret_cast<const char*>(buf.data()), buf.size()));
}

std::string Num(double v, int digits) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*f", digits, v);
  return buf;
}

std::string PhotoRow(size_t index, const LocatedPhoto& p) {
  std::ostringstream row;
  const char* colour = p.ok() ? "#1a7f37" : p.status == "rejected" ? "#b35900" : "#cf222e";
  row << "<tr><td>" << index + 1 << "</td><td>" << HtmlEscape(p.name)
      << "</td><td style=\"color:" << colour << "\">" << p.status << "</td>";
  if (p.ok()) {
    row << "<td>" << Num(p.lat, 7) << ", " << Num(p.lon, 7) << "</td><td>" << Num(p.sigma_m, 2)
        << "</td><td>" << (p.prior_shift_m ? Num(*p.prior_shift_m, 1) : "") << "</td>";
  } else {
    row << "<td></td><td></td><td></td>";
  }
  row << "<td>" << (p.status == "failed" ? "" : Num(p.registration.confidence, 2)) << "</td><td>"
      << HtmlEscape(p.prior_source) << "</td><td>" << HtmlEscape(p.attitude_source) << "</td><td>"
      << HtmlEscape(p.reason) << "</td><td>";
  const std::string thumb = JpegDataUri(p.thumbnail);
  if (!thumb.empty()) row << "<img src=\"" << thumb << "\" alt=\"overlay\">";
  row << "</td></tr>\n";
  return row.str();
}

}  // namespace

std::string LocateReportHtml(const LocateReport& report, const GeoRaster& satellite) {
  std::ostringstream html;
  html << "<!doctype html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
          "<title>geoalign locate</title><style>body{font-family:sans-serif;margin:1.5em}"
          "table{border-collapse:collapse}td,th{border:1px solid #ccc;padding:3px 6px;"
          "font-size:13px;vertical-align:top}img{max-width:320px}"
          "#track{max-width:100%}</style></head><body>\n<h1>geoalign locate</h1>\n<p>"
       << report.photos.size() << " photos: " << report.num_ok << " ok, " << report.num_rejected
       << " rejected, " << report.num_failed << " failed, in " << Num(report.time_s, 1)
       << " s. Satellite: " << HtmlEscape(satellite.path()) << "</p>\n";
  const std::string track = JpegDataUri(LocateTrackImage(report, satellite));
  if (!track.empty()) {
    html << "<p>Track: prior windows in red, prior to fix in yellow, the fixes in green (capture "
            "order, joined in cyan).</p>\n<img id=\"track\" src=\""
         << track << "\" alt=\"track\">\n";
  }
  html << "<table><tr><th>#</th><th>image</th><th>status</th><th>lat, lon</th><th>sigma m</th>"
          "<th>prior shift m</th><th>confidence</th><th>prior</th><th>attitude</th>"
          "<th>reason</th><th>overlay</th></tr>\n";
  for (size_t i = 0; i < report.photos.size(); ++i) html << PhotoRow(i, report.photos[i]);
  html << "</table>\n</body></html>\n";
  return html.str();
}

}  // namespace geoalign
