#include "pipeline/html.h"

#include <algorithm>
#include <filesystem>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace geoalign {

std::string ImageDataUri(const cv::Mat& image, int max_side, int jpeg_quality) {
  if (image.empty()) return "";
  cv::Mat img = image;
  const int side = std::max(img.cols, img.rows);
  if (max_side > 0 && side > max_side) {
    const double f = static_cast<double>(max_side) / side;
    cv::resize(image, img, cv::Size(), f, f, cv::INTER_AREA);
  }
  std::vector<uchar> buf;
  const bool png = img.channels() == 4;
  if (png) {
    cv::imencode(".png", img, buf);
  } else {
    cv::imencode(".jpg", img, buf, {cv::IMWRITE_JPEG_QUALITY, jpeg_quality});
  }
  return std::string("data:image/") + (png ? "png" : "jpeg") + ";base64," +
         Base64Encode(std::string_view(reinterpret_cast<const char*>(buf.data()), buf.size()));
}

std::string ImageFileDataUri(const std::string& path, int max_side) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) return "";
  const cv::Mat img = cv::imread(path, cv::IMREAD_UNCHANGED);
  return ImageDataUri(img, max_side);
}

std::string HtmlPage(const std::string& title, const std::string& body) {
  return "<!doctype html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\n<title>" +
         HtmlEscape(title) +
         "</title>\n<style>\n"
         "body{font-family:system-ui,sans-serif;margin:2em;max-width:1200px;color:#222}\n"
         "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #ccc;padding:4px 8px;"
         "text-align:left}th{background:#f3f3f3}\n"
         ".ok{color:#1a7f37;font-weight:bold}.rejected{color:#b35900;font-weight:bold}"
         ".failed{color:#c62828;font-weight:bold}\n"
         "figure{display:inline-block;margin:0 1em 1em 0;vertical-align:top}"
         "figure img{max-width:560px;border:1px solid #999}figcaption{font-size:90%;color:#555}\n"
         ".warn{background:#fff4e5;border-left:4px solid #b35900;padding:4px 8px}\n"
         "</style></head>\n<body>\n" +
         body +
         "\n<script>\n(function(){var imgs=[].slice.call(document.images);var n=imgs.length;"
         "function one(){if(--n<=0)document.body.setAttribute('data-images-loaded',"
         "String(imgs.filter(function(i){return i.naturalWidth>0}).length));}"
         "if(!n){document.body.setAttribute('data-images-loaded','0');return;}"
         "imgs.forEach(function(i){if(i.complete)one();else{i.onload=one;i.onerror=one;}});})();\n"
         "</script>\n</body></html>\n";
}

}  // namespace geoalign
