#include "register/query_image.h"

#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "core/image_header.h"
#include "register/image_util.h"

namespace geoalign {

QueryImage LoadQueryImage(const std::string& path) {
  RequireDecodableSize(path);  // before the decoder allocates what the header declares
  cv::Mat raw;
  try {
    raw = cv::imread(path, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {  // OpenCV's own size checks throw past its decoders
    throw BadInput(path, "cannot read the image: " + e.err);
  }
  if (raw.empty()) throw BadInput(path, "cannot read the image (missing, corrupt or unsupported)");
  if (raw.depth() == CV_16U) raw.convertTo(raw, CV_8U, 1.0 / 257.0);
  if (raw.depth() != CV_8U) raw.convertTo(raw, CV_8U);
  QueryImage q;
  cv::Mat bgr;
  if (raw.channels() == 4) {
    std::vector<cv::Mat> planes;
    cv::split(raw, planes);
    cv::Mat alpha = planes[3];
    cv::Mat mask;
    cv::threshold(alpha, mask, 127, 255, cv::THRESH_BINARY);
    if (cv::countNonZero(mask) == 0) throw BadInput(path, "the alpha channel marks no valid pixel");
    planes.pop_back();
    cv::merge(planes, bgr);
    if (cv::countNonZero(mask) < static_cast<int>(mask.total())) q.mask = ImageU8FromMat(mask);
  } else if (raw.channels() == 1) {
    cv::cvtColor(raw, bgr, cv::COLOR_GRAY2BGR);
  } else if (raw.channels() == 2) {
    std::vector<cv::Mat> planes;
    cv::split(raw, planes);
    cv::cvtColor(planes[0], bgr, cv::COLOR_GRAY2BGR);
    cv::Mat mask;
    cv::threshold(planes[1], mask, 127, 255, cv::THRESH_BINARY);
    if (cv::countNonZero(mask) < static_cast<int>(mask.total())) q.mask = ImageU8FromMat(mask);
  } else {
    bgr = raw;
  }
  q.image = ImageU8FromMat(bgr);
  return q;
}

}  // namespace geoalign
