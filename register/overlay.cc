#include "register/overlay.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "register/image_util.h"

namespace geoalign {

ImageU8 RenderRegistrationOverlay(const ImageU8& query, const ImageU8& query_mask,
                                  const RasterSource& satellite, const Sim2& satellite_from_query,
                                  const std::vector<Correspondence>& inliers, bool ok, int max_px) {
  const int qw = query.width, qh = query.height;
  std::vector<Eigen::Vector2d> corners = {
      satellite_from_query * Eigen::Vector2d(-0.5, -0.5),
      satellite_from_query * Eigen::Vector2d(qw - 0.5, -0.5),
      satellite_from_query * Eigen::Vector2d(qw - 0.5, qh - 0.5),
      satellite_from_query * Eigen::Vector2d(-0.5, qh - 0.5)};
  double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
  for (const auto& c : corners) {
    x0 = std::min(x0, c.x());
    y0 = std::min(y0, c.y());
    x1 = std::max(x1, c.x());
    y1 = std::max(y1, c.y());
  }
  const double m = 0.25 * std::max(x1 - x0, y1 - y0) + 16;
  cv::Rect win(
      cv::Point(static_cast<int>(std::floor(x0 - m)), static_cast<int>(std::floor(y0 - m))),
      cv::Point(static_cast<int>(std::ceil(x1 + m)), static_cast<int>(std::ceil(y1 + m))));
  win &= cv::Rect(0, 0, satellite.Width(), satellite.Height());
  if (win.width < 2 || win.height < 2) win = cv::Rect(0, 0, satellite.Width(), satellite.Height());
  const double f = std::max(1.0, std::max(win.width, win.height) / static_cast<double>(max_px));
  const int ow = std::max(1, static_cast<int>(std::lround(win.width / f)));
  const int oh = std::max(1, static_cast<int>(std::lround(win.height / f)));
  const RasterWindow rw = satellite.Read(win.x, win.y, win.width, win.height, ow, oh);
  cv::Mat sat = MatFromImageU8(rw.image);
  if (sat.channels() == 1) cv::cvtColor(sat, sat, cv::COLOR_GRAY2BGR);
  // overlay pixel <- satellite pixel: x_o = (x_s - x0 + 0.5) / f - 0.5
  const Sim2 overlay_from_sat(1.0 / f, 0.0,
                              Eigen::Vector2d((-win.x + 0.5) / f - 0.5, (-win.y + 0.5) / f - 0.5));
  const Sim2 overlay_from_query = overlay_from_sat * satellite_from_query;
  const Eigen::Matrix<double, 2, 3> e = overlay_from_query.ToMatrix2x3();
  cv::Mat M(2, 3, CV_64F);
  for (int r = 0; r < 2; ++r)
    for (int c = 0; c < 3; ++c) M.at<double>(r, c) = e(r, c);
  cv::Mat q = MatFromImageU8(query);
  if (q.channels() == 1) cv::cvtColor(q, q, cv::COLOR_GRAY2BGR);
  if (q.channels() == 4) cv::cvtColor(q, q, cv::COLOR_BGRA2BGR);
  cv::Mat qm =
      query_mask.empty() ? cv::Mat(q.size(), CV_8U, cv::Scalar(255)) : MatFromImageU8(query_mask);
  cv::Mat warped, wmask;
  cv::warpAffine(q, warped, M, sat.size(), cv::INTER_AREA);
  cv::warpAffine(qm, wmask, M, sat.size(), cv::INTER_NEAREST, cv::BORDER_CONSTANT, cv::Scalar(0));
  cv::Mat blend;
  cv::addWeighted(sat, 0.5, warped, 0.5, 0, blend);
  cv::Mat out = sat.clone();
  blend.copyTo(out, wmask);
  const cv::Scalar colour = ok ? cv::Scalar(0, 255, 0) : cv::Scalar(0, 0, 255);
  std::vector<cv::Point> poly;
  for (const auto& c : corners) {
    const Eigen::Vector2d p = overlay_from_sat * c;
    poly.emplace_back(static_cast<int>(std::lround(p.x())), static_cast<int>(std::lround(p.y())));
  }
  cv::polylines(out, poly, true, cv::Scalar(0, 255, 255), 2, cv::LINE_AA);
  // The query's top edge, to show the heading.
  cv::line(out, poly[0], poly[1], cv::Scalar(255, 0, 255), 3, cv::LINE_AA);
  for (const auto& c : inliers) {
    const Eigen::Vector2d p = overlay_from_sat * c.satellite;
    const Eigen::Vector2d pq = overlay_from_query * c.query;
    const cv::Point a(static_cast<int>(std::lround(p.x())), static_cast<int>(std::lround(p.y())));
    const cv::Point b(static_cast<int>(std::lround(pq.x())), static_cast<int>(std::lround(pq.y())));
    cv::circle(out, a, 3, colour, 1, cv::LINE_AA);
    cv::line(out, a, b, colour, 1, cv::LINE_AA);
  }
  return ImageU8FromMat(out);
}

}  // namespace geoalign
