#include "georef/geodesy.h"

#include <cmath>
#include <stdexcept>
#include <string>

#include <GeographicLib/Constants.hpp>
#include <GeographicLib/Geocentric.hpp>
#include <GeographicLib/LocalCartesian.hpp>
#include <GeographicLib/PolarStereographic.hpp>
#include <GeographicLib/TransverseMercator.hpp>
#include <GeographicLib/UTMUPS.hpp>

namespace geoalign {

namespace {

void CheckLatLon(double lat_deg, double lon_deg, const char* what) {
  if (!std::isfinite(lat_deg) || !std::isfinite(lon_deg) || std::abs(lat_deg) > 90.0) {
    throw std::invalid_argument(std::string(what) + ": invalid latitude/longitude " +
                                std::to_string(lat_deg) + ", " + std::to_string(lon_deg));
  }
}

void CheckZone(const UtmZone& zone) {
  if (zone.zone < 0 || zone.zone > 60) {
    throw std::invalid_argument("invalid UTM zone " + std::to_string(zone.zone));
  }
}

}  // namespace

int UtmZone::Epsg() const {
  if (zone == 0) return north ? 32661 : 32761;
  return (north ? 32600 : 32700) + zone;
}

UtmZone UtmZoneFor(double lat_deg, double lon_deg) {
  CheckLatLon(lat_deg, lon_deg, "UtmZoneFor");
  UtmZone z;
  z.zone = GeographicLib::UTMUPS::StandardZone(lat_deg, lon_deg);
  z.north = lat_deg >= 0;
  return z;
}

Eigen::Vector2d UtmFromWgs84(double lat_deg, double lon_deg, const UtmZone& zone) {
  CheckLatLon(lat_deg, lon_deg, "UtmFromWgs84");
  CheckZone(zone);
  int zone_out = 0;
  bool north_out = true;
  double x = 0, y = 0, gamma = 0, k = 0;
  GeographicLib::UTMUPS::Forward(lat_deg, lon_deg, zone_out, north_out, x, y, gamma, k, zone.zone);
  if (north_out != zone.north) {
    // The point is across the equator from the requested hemisphere: express
    // its northing with the other false northing (UTM only; UPS throws).
    double x2 = 0, y2 = 0;
    int zone2 = 0;
    GeographicLib::UTMUPS::Transfer(zone_out, north_out, x, y, zone.zone, zone.north, x2, y2,
                                    zone2);
    x = x2;
    y = y2;
  }
  return {x, y};
}

Eigen::Vector2d Wgs84FromUtm(const Eigen::Vector2d& en, const UtmZone& zone) {
  CheckZone(zone);
  double lat = 0, lon = 0;
  GeographicLib::UTMUPS::Reverse(zone.zone, zone.north, en.x(), en.y(), lat, lon);
  return {lat, lon};
}

void UtmConvergenceAndScale(double lat_deg, double lon_deg, const UtmZone& zone,
                            double* convergence_deg, double* scale) {
  CheckLatLon(lat_deg, lon_deg, "UtmConvergenceAndScale");
  CheckZone(zone);
  double x = 0, y = 0, gamma = 0, k = 0;
  if (zone.zone == 0) {
    GeographicLib::PolarStereographic::UPS().Forward(zone.north, lat_deg, lon_deg, x, y, gamma, k);
  } else {
    const double lon0 = 6.0 * zone.zone - 183.0;  // central meridian
    GeographicLib::TransverseMercator::UTM().Forward(lon0, lat_deg, lon_deg, x, y, gamma, k);
  }
  if (convergence_deg) *convergence_deg = gamma;
  if (scale) *scale = k;
}

LocalEnu::LocalEnu(double lat0_deg, double lon0_deg, double h0_m)
    : lat0_(lat0_deg), lon0_(lon0_deg), h0_(h0_m) {
  CheckLatLon(lat0_deg, lon0_deg, "LocalEnu");
  if (!std::isfinite(h0_m)) throw std::invalid_argument("LocalEnu: invalid origin height");
}

Eigen::Vector3d LocalEnu::EnuFromWgs84(double lat_deg, double lon_deg, double h_m) const {
  const GeographicLib::LocalCartesian enu(lat0_, lon0_, h0_, GeographicLib::Geocentric::WGS84());
  Eigen::Vector3d out;
  enu.Forward(lat_deg, lon_deg, h_m, out.x(), out.y(), out.z());
  return out;
}

Eigen::Vector3d LocalEnu::Wgs84FromEnu(const Eigen::Vector3d& p) const {
  const GeographicLib::LocalCartesian enu(lat0_, lon0_, h0_, GeographicLib::Geocentric::WGS84());
  Eigen::Vector3d out;
  enu.Reverse(p.x(), p.y(), p.z(), out.x(), out.y(), out.z());
  return out;
}

Eigen::Vector3d EcefFromWgs84(double lat_deg, double lon_deg, double h_m) {
  Eigen::Vector3d out;
  GeographicLib::Geocentric::WGS84().Forward(lat_deg, lon_deg, h_m, out.x(), out.y(), out.z());
  return out;
}

Eigen::Vector3d Wgs84FromEcef(const Eigen::Vector3d& ecef) {
  Eigen::Vector3d out;
  GeographicLib::Geocentric::WGS84().Reverse(ecef.x(), ecef.y(), ecef.z(), out.x(), out.y(),
                                             out.z());
  return out;
}

double MercatorGroundScale(double lat_deg) {
  // Spherical Web Mercator: scale sec(lat), so a Mercator metre is cos(lat)
  // ground metres. (On the ellipsoid, east-west, it is cos(lat)/sqrt(1 -
  // e^2 sin^2 lat), 0.13% more at 39 degrees; the composition therefore goes
  // through PROJ and ENU, never through this factor.)
  return std::cos(lat_deg * M_PI / 180.0);
}

}  // namespace geoalign
