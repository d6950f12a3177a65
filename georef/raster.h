#pragma once
// Georeferenced rasters through GDAL (only georef/ includes GDAL).
//
// Frames: "pixel" is the raster's pixel grid with the centre of the top-left
// pixel at (0, 0) (contract.md); "crs" is the raster's own CRS (its EPSG code,
// axis order as GDAL's traditional GIS order: x = easting/longitude,
// y = northing/latitude); "wgs84" is latitude/longitude in degrees.

#include <array>
#include <memory>
#include <string>

#include <Eigen/Core>

#include "core/image.h"

namespace geoalign {

// GDAL's affine geotransform, for pixel *corners*: crs_x = gt[0] + col*gt[1] + row*gt[2].
using GeoTransform = std::array<double, 6>;

struct LatLon {
  double lat = 0;
  double lon = 0;
};

class GeoRaster : public RasterSource {
 public:
  // Opens any raster GDAL reads with a geotransform and CRS (GeoTIFF, VRT,
  // JPEG/PNG with world file and .prj). Throws BadInput (exit 3) naming the
  // file for unreadable, corrupt, or non-georeferenced rasters.
  static std::unique_ptr<GeoRaster> Open(const std::string& path);
  ~GeoRaster() override;

  int Width() const override;
  int Height() const override;
  int BandCount() const;
  // Windowed, resampled read (area average, GDAL overviews); 3 channels (RGB,
  // from bands 1-3; grey replicated) and a mask from nodata/alpha.
  RasterWindow Read(int x0, int y0, int w, int h, int out_w, int out_h) const override;

  const std::string& path() const;
  int Epsg() const;  // 0 when the CRS has no EPSG code
  std::string CrsWkt() const;
  const GeoTransform& geo_transform() const;

  // pixel (centre convention) <-> crs
  Eigen::Vector2d CrsFromPixel(const Eigen::Vector2d& pixel) const;
  Eigen::Vector2d PixelFromCrs(const Eigen::Vector2d& crs) const;
  // crs <-> WGS84 (axis order handled explicitly).
  LatLon Wgs84FromCrs(const Eigen::Vector2d& crs) const;
  Eigen::Vector2d CrsFromWgs84(const LatLon& ll) const;
  LatLon Wgs84FromPixel(const Eigen::Vector2d& pixel) const;
  // Ground metres per pixel at `pixel` (Web Mercator corrected by cos(lat);
  // geographic CRSs converted through the ellipsoid).
  double GroundGsdAt(const Eigen::Vector2d& pixel) const;

 private:
  GeoRaster();
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

struct GeoTiffWriteOptions {
  bool cloud_optimized = false;  // COG layout (tiled, overviews)
  int jpeg_quality = 0;          // 0 = lossless (DEFLATE); 1..100 = JPEG compression
  // Resample (bilinear, GDAL warper) a rotated geotransform onto a north-up
  // grid, for viewers that ignore rotation terms; alpha marks the new corners.
  bool north_up = false;
  // Threads compressing the tiles (GDAL's NUM_THREADS); 0 = all cores.
  int num_threads = 0;
  bool IsValid(std::string* error) const;  // jpeg_quality in 0..100, num_threads >= 0
};

// Writes an 8-bit GeoTIFF (1, 3 or 4 bands; a 4th band is alpha) atomically
// (temporary name, then rename). `crs` is "EPSG:NNNN" or WKT.
void WriteGeoTiff(const std::string& path, const ImageU8& image, const GeoTransform& gt,
                  const std::string& crs, const GeoTiffWriteOptions& options = {});

}  // namespace geoalign
