#pragma once
// GDAL helpers internal to georef/ (GDAL headers stay out of the public API).

#include <string>

#include <cpl_error.h>
#include <ogr_spatialref.h>

namespace geoalign {

// GDAL's block cache unless GDAL_CACHEMAX says otherwise.
constexpr long long kGdalCacheBytes = 256LL << 20;

// GDALAllRegister() once per process, and the block cache capped at
// kGdalCacheBytes (GDAL's default is 5% of physical memory).
void EnsureGdalRegistered();

// Silences GDAL's default stderr error handler in this scope (library code
// never prints, design.md) and keeps the last message for our own errors.
class QuietGdalErrors {
 public:
  QuietGdalErrors();
  ~QuietGdalErrors();
  QuietGdalErrors(const QuietGdalErrors&) = delete;
  QuietGdalErrors& operator=(const QuietGdalErrors&) = delete;
  // The last GDAL error message, or `fallback` when there is none.
  std::string LastMessage(const std::string& fallback) const;
};

// The EPSG code of a CRS (auto-identified where the WKT lacks one), 0 if none.
int EpsgOf(const OGRSpatialReference& srs);

// The CRS as WKT2 (2018); empty when OGR cannot export it.
std::string Wkt2Of(const OGRSpatialReference& srs);

}  // namespace geoalign
