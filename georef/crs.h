#pragma once
// A projected (or any) output CRS by EPSG code, through GDAL/OGR (kept out of
// this header): WGS84 latitude/longitude <-> CRS x/y in traditional GIS order
// (x = easting/longitude, y = northing/latitude). Heights pass through
// unchanged (metres above the WGS84 ellipsoid).

#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace geoalign {

class CrsTransform {
 public:
  // Throws std::invalid_argument for an unknown EPSG code.
  explicit CrsTransform(int epsg);
  ~CrsTransform();
  CrsTransform(const CrsTransform&) = delete;
  CrsTransform& operator=(const CrsTransform&) = delete;

  int epsg() const;
  bool IsGeographic() const;
  std::string Name() const;  // e.g. "WGS 84 / UTM zone 13N"
  std::string Wkt() const;   // WKT2

  Eigen::Vector2d CrsFromWgs84(double lat_deg, double lon_deg) const;
  // Many points: (lat, lon, h) -> (x, y, h).
  std::vector<Eigen::Vector3d> CrsFromWgs84(const std::vector<Eigen::Vector3d>& lat_lon_h) const;
  // Returns (lat, lon).
  Eigen::Vector2d Wgs84FromCrs(const Eigen::Vector2d& xy) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace geoalign
