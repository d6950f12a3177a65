#pragma once
// Small helpers for self-contained HTML pages (images inlined as data URIs),
// shared by report.html and summary.html.

#include <string>
#include <string_view>

#include <opencv2/core.hpp>

#include "core/html_text.h"  // HtmlEscape, Base64Encode

namespace geoalign {

// "data:image/jpeg;base64,..." of an image, downscaled to max_side pixels
// (0 = keep); PNG when it has an alpha channel. Empty for an empty image.
std::string ImageDataUri(const cv::Mat& image, int max_side = 0, int jpeg_quality = 85);
// The same from a file; empty when the file cannot be read.
std::string ImageFileDataUri(const std::string& path, int max_side = 0);
// <!doctype html> page with a shared stylesheet around `body`. The page sets
// body[data-images-loaded] once every <img> has loaded (or failed), so a
// headless browser test can tell a page whose pictures are all there.
std::string HtmlPage(const std::string& title, const std::string& body);

}  // namespace geoalign
