// LocateTrackImage (locate/locate_io.h): the track drawn on a raster crop.
#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "locate/locate_io.h"

namespace geoalign {
namespace {

// Satellite pixels of a WGS84 position.
Eigen::Vector2d PixelOf(const GeoRaster& satellite, const LatLon& ll) {
  return satellite.PixelFromCrs(satellite.CrsFromWgs84(ll));
}

struct TrackPoints {
  std::vector<std::optional<Eigen::Vector2d>> prior, fix;
  std::vector<double> prior_radius_px;
  Eigen::Vector2d lo = Eigen::Vector2d::Constant(1e18), hi = Eigen::Vector2d::Constant(-1e18);
  void Grow(const Eigen::Vector2d& p, double r) {
    lo = lo.cwiseMin(p - Eigen::Vector2d::Constant(r));
    hi = hi.cwiseMax(p + Eigen::Vector2d::Constant(r));
  }
};

TrackPoints CollectPoints(const LocateReport& report, const GeoRaster& satellite) {
  TrackPoints t;
  for (const LocatedPhoto& p : report.photos) {
    std::optional<Eigen::Vector2d> prior, fix;
    double radius_px = 0;
    if (p.prior) {
      prior = PixelOf(satellite, *p.prior);
      const double gsd = satellite.GroundGsdAt(*prior);
      radius_px = gsd > 0 ? p.prior_radius_m / gsd : 0;
      // A wide window (area prior) would make the crop the whole raster: it
      // is drawn, but the crop grows by at most 60 m around the centre.
      t.Grow(*prior, std::min(radius_px, 60.0 / std::max(gsd, 1e-9)));
    }
    if (p.ok()) {
      fix = p.satellite_px;
      t.Grow(*fix, 40.0 / std::max(p.satellite_gsd_m, 1e-9));
    }
    t.prior.push_back(prior);
    t.fix.push_back(fix);
    t.prior_radius_px.push_back(radius_px);
  }
  return t;
}

}  // namespace

ImageU8 LocateTrackImage(const LocateReport& report, const GeoRaster& satellite, int max_px) {
  TrackPoints t = CollectPoints(report, satellite);
  if (!(t.hi.x() > t.lo.x())) return {};
  const int x0 = std::max(0, static_cast<int>(std::floor(t.lo.x())));
  const int y0 = std::max(0, static_cast<int>(std::floor(t.lo.y())));
  const int x1 = std::min(satellite.Width(), static_cast<int>(std::ceil(t.hi.x())) + 1);
  const int y1 = std::min(satellite.Height(), static_cast<int>(std::ceil(t.hi.y())) + 1);
  if (x1 <= x0 || y1 <= y0) return {};
  const double k = std::min(1.0, static_cast<double>(max_px) / std::max(x1 - x0, y1 - y0));
  const int w = std::max(1, static_cast<int>(std::lround((x1 - x0) * k)));
  const int h = std::max(1, static_cast<int>(std::lround((y1 - y0) * k)));
  RasterWindow window = satellite.Read(x0, y0, x1 - x0, y1 - y0, w, h);
  cv::Mat rgb(h, w, window.image.channels == 1 ? CV_8UC1 : CV_8UC3, window.image.data.data());
  cv::Mat canvas;
  if (window.image.channels == 1)
    cv::cvtColor(rgb, canvas, cv::COLOR_GRAY2RGB);
  else
    canvas = rgb.clone();
  auto to_canvas = [&](const Eigen::Vector2d& p) {
    return cv::Point(static_cast<int>(std::lround((p.x() - x0 + 0.5) * k - 0.5)),
                     static_cast<int>(std::lround((p.y() - y0 + 0.5) * k - 0.5)));
  };
  const cv::Scalar red(230, 40, 40), yellow(250, 220, 0), green(40, 220, 60), cyan(0, 200, 230);
  std::optional<cv::Point> last_fix;
  for (size_t i = 0; i < t.fix.size(); ++i) {
    if (t.prior[i]) {
      cv::circle(canvas, to_canvas(*t.prior[i]),
                 std::max(2, static_cast<int>(t.prior_radius_px[i] * k)), red, 1, cv::LINE_AA);
      cv::drawMarker(canvas, to_canvas(*t.prior[i]), red, cv::MARKER_CROSS, 8, 1);
    }
    if (!t.fix[i]) continue;
    const cv::Point f = to_canvas(*t.fix[i]);
    if (t.prior[i]) cv::line(canvas, to_canvas(*t.prior[i]), f, yellow, 1, cv::LINE_AA);
    if (last_fix) cv::line(canvas, *last_fix, f, cyan, 1, cv::LINE_AA);
    cv::circle(canvas, f, 3, green, cv::FILLED, cv::LINE_AA);
    cv::putText(canvas, std::to_string(i + 1), f + cv::Point(4, -4), cv::FONT_HERSHEY_SIMPLEX, 0.4,
                green, 1, cv::LINE_AA);
    last_fix = f;
  }
  ImageU8 out(w, h, 3);
  std::copy(canvas.data, canvas.data + out.data.size(), out.data.begin());
  return out;
}

}  // namespace geoalign
