#pragma once
// Geodesy through GeographicLib: UTM/UPS, local ENU, geocentric.
// Heights are metres above the WGS84 ellipsoid.

#include <Eigen/Core>

namespace geoalign {

struct UtmZone {
  int zone = 0;  // 1..60, 0 for UPS
  bool north = true;
  int Epsg() const;  // 326zz / 327zz (32661 / 32761 for UPS)
};

// The standard zone for a WGS84 position.
UtmZone UtmZoneFor(double lat_deg, double lon_deg);
// Easting/northing in the given zone (forced, even outside its standard range).
Eigen::Vector2d UtmFromWgs84(double lat_deg, double lon_deg, const UtmZone& zone);
// Returns (lat, lon).
Eigen::Vector2d Wgs84FromUtm(const Eigen::Vector2d& en, const UtmZone& zone);
// Grid convergence (degrees, angle from true north to grid north, positive
// when grid north is east of true north) and point scale k at a position.
void UtmConvergenceAndScale(double lat_deg, double lon_deg, const UtmZone& zone,
                            double* convergence_deg, double* scale);

// A local East-North-Up frame at an origin.
class LocalEnu {
 public:
  LocalEnu(double lat0_deg, double lon0_deg, double h0_m);
  Eigen::Vector3d EnuFromWgs84(double lat_deg, double lon_deg, double h_m) const;
  // Returns (lat, lon, h).
  Eigen::Vector3d Wgs84FromEnu(const Eigen::Vector3d& p) const;  // p in ENU metres
  double lat0() const { return lat0_; }
  double lon0() const { return lon0_; }
  double h0() const { return h0_; }

 private:
  double lat0_, lon0_, h0_;
};

// WGS84 geodetic (lat, lon, h) <-> ECEF metres.
Eigen::Vector3d EcefFromWgs84(double lat_deg, double lon_deg, double h_m);
Eigen::Vector3d Wgs84FromEcef(const Eigen::Vector3d& ecef);

// One Web Mercator metre is cos(lat) ground metres.
double MercatorGroundScale(double lat_deg);

}  // namespace geoalign
