#pragma once
// Whether a satellite raster covers the area of the photos' GPS positions,
// checked up front by `run`, `georef` and `locate` (issue 17): a raster of
// another place is bad input (exit 3, naming it and saying how far the photos
// are from it) before any reconstruction or registration minute is spent.
//
// The footprint is the raster's pixel rectangle; a WGS84 position is taken
// into it through GDAL/OGR (the raster's CRS and geotransform), and its
// distance from the footprint is the geodesic (WGS84 ellipsoid) from the
// position to the nearest footprint point. The GPS area is the box of the
// positions in the raster's pixel frame: a flight that surrounds a small
// raster, with no photo inside it, is still covered.

#include <string>
#include <vector>

#include "georef/raster.h"

namespace geoalign {

struct GpsCoverageOptions {
  // Positions up to this far outside the footprint count as covered: GPS
  // error, and the ground a camera at the edge of the flight sees beyond
  // its own position (about its height for a 90-degree lens).
  double margin_m = 500.0;
  bool IsValid(std::string* error) const;  // margin_m >= 0 and finite
};

struct GpsPosition {
  std::string name;  // the photo
  LatLon position;
};

struct GpsCoverageReport {
  int num_positions = 0;
  int num_outside = 0;         // more than margin_m outside the footprint
  double area_distance_m = 0;  // the GPS area's gap to the footprint (0 when they overlap)
  double nearest_m = 0;        // the position nearest to the footprint: its distance
  std::string nearest_name;
  LatLon nearest;
  double farthest_m = 0;  // the position farthest outside: its distance
  std::string farthest_name;
  // The footprint's WGS84 extent (its corners), for messages.
  double min_lat = 0, max_lat = 0, min_lon = 0, max_lon = 0;
  // The area is covered: it reaches the footprint within the margin.
  bool covered = true;
};

// Distances of `positions` (none: a report with covered = true) from
// `raster`'s footprint.
GpsCoverageReport MeasureGpsCoverage(const GeoRaster& raster,
                                     const std::vector<GpsPosition>& positions,
                                     const GpsCoverageOptions& options = {});

// The check: throws BadInput naming the raster when the photos' GPS area is
// not covered (the message says how far the photos are, and what to do);
// returns a warning (empty when there is none) when only some positions lie
// outside, whose photos the raster cannot place.
std::string CheckRasterCoversGps(const GeoRaster& raster, const std::vector<GpsPosition>& positions,
                                 const GpsCoverageOptions& options = {});

}  // namespace geoalign
