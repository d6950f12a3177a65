#include "georef/crs.h"

#include <mutex>
#include <stdexcept>

#include <cpl_conv.h>
#include <ogr_spatialref.h>

#include "georef/gdal_util.h"

namespace geoalign {

struct CrsTransform::Impl {
  int epsg = 0;
  OGRSpatialReference srs;
  OGRSpatialReference wgs84;
  std::unique_ptr<OGRCoordinateTransformation> crs_from_wgs84;
  std::unique_ptr<OGRCoordinateTransformation> wgs84_from_crs;
  mutable std::mutex mutex;  // OGR transformations are not thread-safe
};

CrsTransform::CrsTransform(int epsg) : impl_(std::make_unique<Impl>()) {
  EnsureGdalRegistered();
  QuietGdalErrors quiet;
  impl_->epsg = epsg;
  if (epsg <= 0 || impl_->srs.importFromEPSG(epsg) != OGRERR_NONE) {
    throw std::invalid_argument("unknown CRS EPSG:" + std::to_string(epsg) + " (" +
                                quiet.LastMessage("not in the EPSG database") + ")");
  }
  impl_->srs.SetAxisMappingStrategy(OAMS_TRADITIONAL_GIS_ORDER);
  impl_->wgs84.importFromEPSG(4326);
  impl_->wgs84.SetAxisMappingStrategy(OAMS_TRADITIONAL_GIS_ORDER);
  impl_->crs_from_wgs84.reset(OGRCreateCoordinateTransformation(&impl_->wgs84, &impl_->srs));
  impl_->wgs84_from_crs.reset(OGRCreateCoordinateTransformation(&impl_->srs, &impl_->wgs84));
  if (!impl_->crs_from_wgs84 || !impl_->wgs84_from_crs) {
    throw std::invalid_argument("EPSG:" + std::to_string(epsg) +
                                " cannot be transformed to WGS84 (" +
                                quiet.LastMessage("no transformation") + ")");
  }
}

CrsTransform::~CrsTransform() = default;

int CrsTransform::epsg() const { return impl_->epsg; }
bool CrsTransform::IsGeographic() const { return impl_->srs.IsGeographic(); }

std::string CrsTransform::Name() const {
  const char* name = impl_->srs.GetName();
  return name ? name : "";
}

std::string CrsTransform::Wkt() const { return Wkt2Of(impl_->srs); }

Eigen::Vector2d CrsTransform::CrsFromWgs84(double lat_deg, double lon_deg) const {
  double x = lon_deg, y = lat_deg;
  std::lock_guard<std::mutex> lock(impl_->mutex);
  QuietGdalErrors quiet;
  if (!impl_->crs_from_wgs84->Transform(1, &x, &y)) {
    throw std::invalid_argument(
        "cannot transform WGS84 point to EPSG:" + std::to_string(impl_->epsg) + " (" +
        quiet.LastMessage("out of domain") + ")");
  }
  return {x, y};
}

std::vector<Eigen::Vector3d> CrsTransform::CrsFromWgs84(
    const std::vector<Eigen::Vector3d>& lat_lon_h) const {
  const size_t n = lat_lon_h.size();
  std::vector<double> x(n), y(n);
  for (size_t i = 0; i < n; ++i) {
    x[i] = lat_lon_h[i].y();
    y[i] = lat_lon_h[i].x();
  }
  std::vector<int> ok(n, 0);
  {
    std::lock_guard<std::mutex> lock(impl_->mutex);
    QuietGdalErrors quiet;
    if (n > 0 && !impl_->crs_from_wgs84->Transform(static_cast<int>(n), x.data(), y.data(), nullptr,
                                                   ok.data())) {
      throw std::invalid_argument(
          "cannot transform WGS84 points to EPSG:" + std::to_string(impl_->epsg) + " (" +
          quiet.LastMessage("out of domain") + ")");
    }
  }
  std::vector<Eigen::Vector3d> out(n);
  for (size_t i = 0; i < n; ++i) {
    if (!ok[i]) {
      throw std::invalid_argument("cannot transform a WGS84 point to EPSG:" +
                                  std::to_string(impl_->epsg));
    }
    out[i] = Eigen::Vector3d(x[i], y[i], lat_lon_h[i].z());
  }
  return out;
}

Eigen::Vector2d CrsTransform::Wgs84FromCrs(const Eigen::Vector2d& xy) const {
  double x = xy.x(), y = xy.y();
  std::lock_guard<std::mutex> lock(impl_->mutex);
  QuietGdalErrors quiet;
  if (!impl_->wgs84_from_crs->Transform(1, &x, &y)) {
    throw std::invalid_argument("cannot transform EPSG:" + std::to_string(impl_->epsg) +
                                " point to WGS84 (" + quiet.LastMessage("out of domain") + ")");
  }
  return {y, x};
}

}  // namespace geoalign
