#pragma once
// A digital elevation model as the vertical reference (`--dem RASTER`).
//
// Any single-band raster GDAL opens with a geotransform and a CRS. Its values
// are heights in metres; they are turned into WGS84 ellipsoidal heights
// through PROJ:
//   - a DEM whose CRS is compound (horizontal + vertical) uses its own
//     vertical CRS;
//   - otherwise `DemOptions::vertical` says what the values are: "ellipsoid"
//     (heights above the WGS84 ellipsoid) or "EPSG:NNNN" (a vertical CRS,
//     e.g. EPSG:5773, EGM96 heights, the datum of SRTM);
//   - "auto" (the default) takes the DEM's own vertical CRS and, when it names
//     none, EGM96 (EPSG:5773), and says so (`assumed_datum`).
// A geoid model PROJ does not have installed is an error, never a silent
// no-op (PROJ's ballpark fallback is refused).

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "georef/raster.h"

namespace geoalign {

struct DemOptions {
  std::string vertical = "auto";  // "auto", "ellipsoid" or "EPSG:NNNN"
  bool IsValid(std::string* error) const;
};

class DemRaster {
 public:
  // Throws BadInput naming the file: missing, not a raster, no geotransform or
  // CRS, more than one band, or a vertical datum PROJ cannot convert.
  static std::unique_ptr<DemRaster> Open(const std::string& path, const DemOptions& options = {});
  ~DemRaster();
  DemRaster(const DemRaster&) = delete;
  DemRaster& operator=(const DemRaster&) = delete;

  // WGS84 ellipsoidal height of the ground at (lat, lon), bilinear between
  // the four nearest posts; nullopt outside the DEM or where a post is nodata.
  // Thread-safe.
  std::optional<double> EllipsoidalHeightAt(double lat, double lon) const;

  const std::string& path() const;
  // What the raster's values are, e.g. "EGM96 height (EPSG:5773)" or "WGS84 ellipsoid".
  const std::string& vertical_datum() const;
  // True when the DEM named no vertical datum and "auto" assumed EGM96.
  bool assumed_datum() const;

 private:
  DemRaster();
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Writes a DEM as a single-band Float32 GeoTIFF (DEFLATE, tiled), atomically:
// `heights` row-major, top row first, `width` x `height` posts at the pixel
// centres of `gt` in `crs` (e.g. "EPSG:32613"; "EPSG:32613+5773" for
// orthometric heights). Non-finite heights and `nodata` mark holes. Throws
// BadInput naming the file when it cannot be written (e.g. a full disk).
void WriteDemGeoTiff(const std::string& path, const std::vector<float>& heights, int width,
                     int height, const GeoTransform& gt, const std::string& crs,
                     float nodata = -9999.0f);

}  // namespace geoalign
