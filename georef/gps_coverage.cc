#include "georef/gps_coverage.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <optional>

#include <GeographicLib/Geodesic.hpp>

#include "core/error.h"
#include "core/options.h"

namespace geoalign {
namespace {

double GeodesicM(const LatLon& a, const LatLon& b) {
  double s = 0;
  GeographicLib::Geodesic::WGS84().Inverse(a.lat, a.lon, b.lat, b.lon, s);
  return s;
}

// The raster's pixel rectangle (pixel centres at integers: its edges at -0.5
// and W - 0.5).
struct Footprint {
  Eigen::Vector2d min, max;
  Eigen::Vector2d Clamp(const Eigen::Vector2d& p) const { return p.cwiseMax(min).cwiseMin(max); }
};

// `ll` in the raster's pixel frame; nullopt when the raster's CRS cannot
// take it (far outside a projection's domain).
std::optional<Eigen::Vector2d> PixelOf(const GeoRaster& raster, const LatLon& ll) {
  try {
    const Eigen::Vector2d px = raster.PixelFromCrs(raster.CrsFromWgs84(ll));
    if (std::isfinite(px.x()) && std::isfinite(px.y())) return px;
  } catch (const std::invalid_argument&) {
  }
  return std::nullopt;
}

// Points along the footprint's edges in WGS84 (16 per edge).
std::vector<LatLon> FootprintOutline(const GeoRaster& raster, const Footprint& f) {
  std::vector<LatLon> out;
  const Eigen::Vector2d c[4] = {f.min, {f.max.x(), f.min.y()}, f.max, {f.min.x(), f.max.y()}};
  for (int e = 0; e < 4; ++e) {
    for (int k = 0; k < 16; ++k) {
      out.push_back(raster.Wgs84FromPixel(c[e] + (c[(e + 1) % 4] - c[e]) * (k / 16.0)));
    }
  }
  return out;
}

// Geodesic distance from `ll` to the footprint (0 inside).
double DistanceM(const GeoRaster& raster, const Footprint& f, const std::vector<LatLon>& outline,
                 const LatLon& ll, std::optional<Eigen::Vector2d>* pixel) {
  *pixel = PixelOf(raster, ll);
  if (*pixel) {
    const Eigen::Vector2d q = f.Clamp(**pixel);
    if (q == **pixel) return 0.0;
    return GeodesicM(ll, raster.Wgs84FromPixel(q));
  }
  double best = std::numeric_limits<double>::infinity();
  for (const LatLon& o : outline) best = std::min(best, GeodesicM(ll, o));
  return best;
}

// The gap between the box of the positions' pixels and the footprint, in
// metres (0 when they overlap).
double AreaGapM(const GeoRaster& raster, const Footprint& f, const Eigen::Vector2d& lo,
                const Eigen::Vector2d& hi) {
  Eigen::Vector2d a, b;  // nearest points of the box and the footprint
  for (int k = 0; k < 2; ++k) {
    if (hi[k] < f.min[k]) {
      a[k] = hi[k];
      b[k] = f.min[k];
    } else if (lo[k] > f.max[k]) {
      a[k] = lo[k];
      b[k] = f.max[k];
    } else {
      a[k] = std::max(lo[k], f.min[k]);
      b[k] = a[k];
    }
  }
  if (a == b) return 0.0;
  try {
    return GeodesicM(raster.Wgs84FromPixel(a), raster.Wgs84FromPixel(b));
  } catch (const std::invalid_argument&) {
    return std::numeric_limits<double>::infinity();
  }
}

std::string Distance(double m) {
  char buf[64];
  if (m < 10000) {
    std::snprintf(buf, sizeof(buf), "%.0f m", m);
  } else {
    std::snprintf(buf, sizeof(buf), "%.1f km", m / 1000);
  }
  return buf;
}

}  // namespace

bool GpsCoverageOptions::IsValid(std::string* error) const {
  if (!(margin_m >= 0 && std::isfinite(margin_m))) {
    return *error = "the GPS coverage margin must be >= 0 metres", false;
  }
  return true;
}

GpsCoverageReport MeasureGpsCoverage(const GeoRaster& raster,
                                     const std::vector<GpsPosition>& positions,
                                     const GpsCoverageOptions& options) {
  ThrowIfInvalid(options, "GPS coverage options");
  GpsCoverageReport r;
  const Footprint f{Eigen::Vector2d(-0.5, -0.5),
                    Eigen::Vector2d(raster.Width() - 0.5, raster.Height() - 0.5)};
  const std::vector<LatLon> outline = FootprintOutline(raster, f);
  r.min_lat = r.max_lat = outline[0].lat;
  r.min_lon = r.max_lon = outline[0].lon;
  for (const LatLon& o : outline) {
    r.min_lat = std::min(r.min_lat, o.lat);
    r.max_lat = std::max(r.max_lat, o.lat);
    r.min_lon = std::min(r.min_lon, o.lon);
    r.max_lon = std::max(r.max_lon, o.lon);
  }
  r.num_positions = static_cast<int>(positions.size());
  if (positions.empty()) return r;
  const double inf = std::numeric_limits<double>::infinity();
  Eigen::Vector2d lo(inf, inf), hi(-inf, -inf);
  bool all_in_pixels = true;
  r.nearest_m = inf;
  for (const GpsPosition& p : positions) {
    std::optional<Eigen::Vector2d> px;
    const double d = DistanceM(raster, f, outline, p.position, &px);
    if (px) {
      lo = lo.cwiseMin(*px);
      hi = hi.cwiseMax(*px);
    } else {
      all_in_pixels = false;
    }
    r.num_outside += d > options.margin_m;
    if (d < r.nearest_m) {
      r.nearest_m = d;
      r.nearest_name = p.name;
      r.nearest = p.position;
    }
    if (d > r.farthest_m) {
      r.farthest_m = d;
      r.farthest_name = p.name;
    }
  }
  // The box of the positions when the raster's CRS takes them all, else
  // (positions half a world away) the nearest position's distance.
  r.area_distance_m = all_in_pixels ? AreaGapM(raster, f, lo, hi) : r.nearest_m;
  r.area_distance_m = std::min(r.area_distance_m, r.nearest_m);
  r.covered = r.area_distance_m <= options.margin_m;
  return r;
}

std::string CheckRasterCoversGps(const GeoRaster& raster, const std::vector<GpsPosition>& positions,
                                 const GpsCoverageOptions& options) {
  const GpsCoverageReport r = MeasureGpsCoverage(raster, positions, options);
  char span[160];
  std::snprintf(span, sizeof(span), "it spans latitude %.5f..%.5f, longitude %.5f..%.5f", r.min_lat,
                r.max_lat, r.min_lon, r.max_lon);
  if (!r.covered) {
    char where[96];
    std::snprintf(where, sizeof(where), "%.5f, %.5f", r.nearest.lat, r.nearest.lon);
    throw BadInput(raster.path(),
                   "does not cover the photos: their GPS positions (" +
                       std::to_string(r.num_positions) + " photos) lie " +
                       Distance(r.area_distance_m) + " from the raster (the nearest, " +
                       r.nearest_name + ", at " + where + "; " + span +
                       "); give a raster of the flight's area, or --no-gps-prior if the "
                       "photos' GPS is wrong");
  }
  if (r.num_outside == 0) return "";
  return raster.path() + ": " + std::to_string(r.num_outside) + " of " +
         std::to_string(r.num_positions) + " photos' GPS positions lie outside the raster (up to " +
         Distance(r.farthest_m) + ", e.g. " + r.farthest_name + "; " + span +
         "): the raster cannot place those parts of the flight";
}

}  // namespace geoalign
