#include "georef/dem.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <mutex>

#include <gdal_priv.h>
#include <ogr_spatialref.h>

#include "core/error.h"
#include "core/file_util.h"
#include "georef/gdal_util.h"

namespace geoalign {

namespace {

constexpr int kEgm96HeightEpsg = 5773;

// "EPSG:5773" -> 5773; 0 if `s` is not of that form.
int ParseEpsg(const std::string& s) {
  if (s.rfind("EPSG:", 0) != 0 || s.size() <= 5) return 0;
  for (size_t i = 5; i < s.size(); ++i) {
    if (s[i] < '0' || s[i] > '9') return 0;
  }
  return std::stoi(s.substr(5));
}

}  // namespace

bool DemOptions::IsValid(std::string* error) const {
  if (vertical == "auto" || vertical == "ellipsoid" || ParseEpsg(vertical) > 0) return true;
  if (error)
    *error = "vertical must be \"auto\", \"ellipsoid\" or \"EPSG:NNNN\", not \"" + vertical + "\"";
  return false;
}

struct DemRaster::Impl {
  std::string path;
  GDALDatasetUniquePtr dataset;
  GDALRasterBand* band = nullptr;
  int width = 0, height = 0;
  std::array<double, 6> inv_gt{};
  bool has_nodata = false;
  double nodata = 0;
  OGRSpatialReference horizontal, wgs84;
  std::unique_ptr<OGRCoordinateTransformation> dem_from_wgs84;
  // (lon, lat, DEM height) -> (lon, lat, ellipsoidal height); null for "ellipsoid".
  std::unique_ptr<OGRCoordinateTransformation> ellipsoidal_from_dem_height;
  std::string vertical_datum;
  bool assumed_datum = false;
  mutable std::mutex mutex;  // GDAL datasets and OGR transformations are not thread-safe
};

DemRaster::DemRaster() : impl_(std::make_unique<Impl>()) {}
DemRaster::~DemRaster() = default;
const std::string& DemRaster::path() const { return impl_->path; }
const std::string& DemRaster::vertical_datum() const { return impl_->vertical_datum; }
bool DemRaster::assumed_datum() const { return impl_->assumed_datum; }

std::unique_ptr<DemRaster> DemRaster::Open(const std::string& path, const DemOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) throw UsageError("--dem-vertical: " + why);
  EnsureGdalRegistered();
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) throw BadInput(path, "DEM not found");
  if (std::filesystem::is_directory(path, ec))
    throw BadInput(path, "is a folder, not a DEM raster");
  QuietGdalErrors quiet;
  std::unique_ptr<DemRaster> dem(new DemRaster());
  Impl& d = *dem->impl_;
  d.path = path;
  d.dataset.reset(GDALDataset::Open(path.c_str(), GDAL_OF_RASTER | GDAL_OF_READONLY));
  if (!d.dataset)
    throw BadInput(path,
                   "not a raster GDAL can read (" + quiet.LastMessage("unknown format") + ")");
  if (d.dataset->GetRasterCount() != 1) {
    throw BadInput(path, "has " + std::to_string(d.dataset->GetRasterCount()) +
                             " bands; a DEM has one band of heights");
  }
  d.band = d.dataset->GetRasterBand(1);
  d.width = d.dataset->GetRasterXSize();
  d.height = d.dataset->GetRasterYSize();
  if (d.width < 2 || d.height < 2) throw BadInput(path, "a DEM needs at least 2 x 2 posts");
  std::array<double, 6> gt{};
  if (d.dataset->GetGeoTransform(gt.data()) != CE_None) {
    throw BadInput(path, "has no geotransform: the DEM is not georeferenced");
  }
  if (!GDALInvGeoTransform(gt.data(), d.inv_gt.data()))
    throw BadInput(path, "has a singular geotransform");
  const OGRSpatialReference* srs = d.dataset->GetSpatialRef();
  if (srs == nullptr || srs->IsEmpty()) throw BadInput(path, "has no CRS");
  int has_nodata = 0;
  d.nodata = d.band->GetNoDataValue(&has_nodata);
  d.has_nodata = has_nodata != 0;

  // The vertical datum: the DEM's own vertical CRS, or the one the options name.
  int vertical_epsg = 0;
  if (srs->IsCompound()) {
    const char* code = srs->GetAuthorityCode("VERT_CS");
    if (code == nullptr)
      throw BadInput(path, "its compound CRS has a vertical CRS without an EPSG code");
    vertical_epsg = std::atoi(code);
  }
  if (vertical_epsg == 0) {
    if (options.vertical == "ellipsoid") {
      d.vertical_datum = "WGS84 ellipsoid";
    } else if (options.vertical == "auto") {
      vertical_epsg = kEgm96HeightEpsg;
      d.assumed_datum = true;
    } else {
      vertical_epsg = ParseEpsg(options.vertical);
    }
  }
  d.horizontal = *srs;
  if (d.horizontal.IsCompound()) d.horizontal.StripVertical();
  d.horizontal.SetAxisMappingStrategy(OAMS_TRADITIONAL_GIS_ORDER);
  d.wgs84.importFromEPSG(4326);
  d.wgs84.SetAxisMappingStrategy(OAMS_TRADITIONAL_GIS_ORDER);
  d.dem_from_wgs84.reset(OGRCreateCoordinateTransformation(&d.wgs84, &d.horizontal));
  if (!d.dem_from_wgs84)
    throw BadInput(path,
                   "its CRS cannot be reached from WGS84 (" + quiet.LastMessage("PROJ") + ")");

  if (vertical_epsg != 0) {
    OGRSpatialReference vertical, source, target;
    if (vertical.importFromEPSG(vertical_epsg) != OGRERR_NONE || !vertical.IsVertical()) {
      throw BadInput(path, "EPSG:" + std::to_string(vertical_epsg) + " is not a vertical CRS");
    }
    const char* name = vertical.GetName();
    d.vertical_datum =
        std::string(name ? name : "vertical CRS") + " (EPSG:" + std::to_string(vertical_epsg) + ")";
    OGRSpatialReference wgs84_2d;
    wgs84_2d.importFromEPSG(4326);
    source.SetCompoundCS(("WGS 84 + " + d.vertical_datum).c_str(), &wgs84_2d, &vertical);
    target.importFromEPSG(4979);  // WGS 84 geographic 3D: ellipsoidal heights
    source.SetAxisMappingStrategy(OAMS_TRADITIONAL_GIS_ORDER);
    target.SetAxisMappingStrategy(OAMS_TRADITIONAL_GIS_ORDER);
    OGRCoordinateTransformationOptions ct_options;
    ct_options.SetBallparkAllowed(
        false);  // a missing geoid grid must fail, not pass heights through
    d.ellipsoidal_from_dem_height.reset(
        OGRCreateCoordinateTransformation(&source, &target, ct_options));
    // Check the conversion once, at the DEM's centre.
    double x = gt[0] + 0.5 * d.width * gt[1] + 0.5 * d.height * gt[2];
    double y = gt[3] + 0.5 * d.width * gt[4] + 0.5 * d.height * gt[5];
    std::unique_ptr<OGRCoordinateTransformation> wgs84_from_dem(
        OGRCreateCoordinateTransformation(&d.horizontal, &d.wgs84));
    double z = 0;
    if (!d.ellipsoidal_from_dem_height || !wgs84_from_dem ||
        !wgs84_from_dem->Transform(1, &x, &y) ||
        !d.ellipsoidal_from_dem_height->Transform(1, &x, &y, &z) || !std::isfinite(z)) {
      throw BadInput(path,
                     "PROJ cannot turn " + d.vertical_datum +
                         " heights into ellipsoidal heights here (is its geoid grid installed?)");
    }
  }
  return dem;
}

std::optional<double> DemRaster::EllipsoidalHeightAt(double lat, double lon) const {
  const Impl& d = *impl_;
  std::lock_guard<std::mutex> lock(d.mutex);
  QuietGdalErrors quiet;
  double x = lon, y = lat;
  if (!d.dem_from_wgs84->Transform(1, &x, &y)) return std::nullopt;
  const double u = d.inv_gt[0] + x * d.inv_gt[1] + y * d.inv_gt[2];
  const double v = d.inv_gt[3] + x * d.inv_gt[4] + y * d.inv_gt[5];
  if (!(u >= 0 && v >= 0 && u <= d.width && v <= d.height)) return std::nullopt;
  // Posts at pixel centres; bilinear between the four around (u, v), clamped at the border.
  const int x0 = std::clamp(static_cast<int>(std::floor(u - 0.5)), 0, d.width - 2);
  const int y0 = std::clamp(static_cast<int>(std::floor(v - 0.5)), 0, d.height - 2);
  const double fx = std::clamp(u - 0.5 - x0, 0.0, 1.0), fy = std::clamp(v - 0.5 - y0, 0.0, 1.0);
  std::array<double, 4> post{};
  if (d.band->RasterIO(GF_Read, x0, y0, 2, 2, post.data(), 2, 2, GDT_Float64, 0, 0) != CE_None) {
    return std::nullopt;
  }
  for (double p : post) {
    if (!std::isfinite(p) || (d.has_nodata && p == d.nodata)) return std::nullopt;
  }
  double h =
      (1 - fy) * ((1 - fx) * post[0] + fx * post[1]) + fy * ((1 - fx) * post[2] + fx * post[3]);
  if (d.ellipsoidal_from_dem_height) {
    double lo = lon, la = lat;
    if (!d.ellipsoidal_from_dem_height->Transform(1, &lo, &la, &h) || !std::isfinite(h))
      return std::nullopt;
  }
  return h;
}

void WriteDemGeoTiff(const std::string& path, const std::vector<float>& heights, int width,
                     int height, const GeoTransform& gt, const std::string& crs, float nodata) {
  if (width < 2 || height < 2 || heights.size() != static_cast<size_t>(width) * height) {
    throw std::invalid_argument("WriteDemGeoTiff: need width x height >= 2 x 2 heights for " +
                                path);
  }
  EnsureGdalRegistered();
  QuietGdalErrors quiet;
  OGRSpatialReference srs;
  if (srs.SetFromUserInput(crs.c_str()) != OGRERR_NONE) {
    throw std::invalid_argument("WriteDemGeoTiff: unknown CRS '" + crs + "'");
  }
  std::vector<float> posts(heights);
  for (float& h : posts) {
    if (!std::isfinite(h)) h = nodata;
  }
  GDALDriver* driver = GetGDALDriverManager()->GetDriverByName("GTiff");
  if (!driver) throw std::runtime_error("GDAL lacks the GTiff driver");
  CPLStringList co;
  co.SetNameValue("COMPRESS", "DEFLATE");
  co.SetNameValue("PREDICTOR", "3");  // floating point
  co.SetNameValue("TILED", "YES");
  AtomicOutput out(path);
  {
    GDALDatasetUniquePtr ds(
        driver->Create(out.temp_path().c_str(), width, height, 1, GDT_Float32, co.List()));
    if (!ds)
      throw BadInput(path, "cannot write the DEM (" + quiet.LastMessage("create failed") + ")");
    GeoTransform g = gt;
    ds->SetGeoTransform(g.data());
    ds->SetSpatialRef(&srs);
    GDALRasterBand* band = ds->GetRasterBand(1);
    band->SetNoDataValue(nodata);
    CPLErrorReset();
    if (band->RasterIO(GF_Write, 0, 0, width, height, posts.data(), width, height, GDT_Float32, 0,
                       0) != CE_None) {
      throw BadInput(path, "cannot write the DEM (" + quiet.LastMessage("write failed") + ")");
    }
    ds->FlushCache();
    ds.reset();  // closed (and its last blocks written) before the check and the rename
    if (CPLGetLastErrorType() == CE_Failure || CPLGetLastErrorType() == CE_Fatal) {
      throw BadInput(path, "cannot write the DEM (" + quiet.LastMessage("flush failed") + ")");
    }
  }
  out.Commit();
}

}  // namespace geoalign
