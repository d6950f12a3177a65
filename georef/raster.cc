#include "georef/raster.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <mutex>
#include <vector>

#include <GeographicLib/Geodesic.hpp>
#include <cpl_conv.h>
#include <cpl_error.h>
#include <cpl_string.h>
#include <gdal_priv.h>
#include <gdalwarper.h>
#include <ogr_spatialref.h>

#include "core/error.h"
#include "core/file_util.h"
#include "core/parallel.h"
#include "georef/gdal_util.h"

namespace geoalign {

namespace fs = std::filesystem;

namespace {

// The .prj beside a raster with a world file ("a.png" -> "a.prj", or "a.png.prj").
std::string FindPrjBeside(const std::string& path) {
  const fs::path p(path);
  for (const fs::path& candidate :
       {fs::path(p).replace_extension(".prj"), fs::path(path + ".prj")}) {
    std::error_code ec;
    if (fs::is_regular_file(candidate, ec)) return candidate.string();
  }
  return "";
}

}  // namespace

struct GeoRaster::Impl {
  std::string path;
  GDALDatasetUniquePtr dataset;
  GeoTransform gt{};
  GeoTransform inv_gt{};
  OGRSpatialReference srs;
  OGRSpatialReference wgs84;
  std::unique_ptr<OGRCoordinateTransformation> wgs84_from_crs;
  std::unique_ptr<OGRCoordinateTransformation> crs_from_wgs84;
  int epsg = 0;

  // Bands used for colour (1-based), 1 or 3 of them, and the alpha band (0 = none).
  std::vector<int> color_bands;
  int alpha_band = 0;
  bool has_nodata = false;
  double nodata = 0;
  bool paletted = false;
  std::vector<std::array<uint8_t, 4>> palette;  // RGBA per index
  // Linear stretch for non-8-bit data: byte = (v - offset) * gain.
  bool stretch = false;
  double stretch_offset = 0, stretch_gain = 1;

  // GDAL datasets and OGR transformations are not thread-safe.
  mutable std::mutex mutex;
};

GeoRaster::GeoRaster() : impl_(std::make_unique<Impl>()) {}
GeoRaster::~GeoRaster() = default;

std::unique_ptr<GeoRaster> GeoRaster::Open(const std::string& path) {
  EnsureGdalRegistered();
  const bool virtual_path = path.rfind("/vsi", 0) == 0;
  std::error_code ec;
  if (!virtual_path && !fs::exists(path, ec)) throw BadInput(path, "raster not found");
  if (!virtual_path && fs::is_directory(path, ec))
    throw BadInput(path, "is a folder, not a raster");

  std::unique_ptr<GeoRaster> raster(new GeoRaster());
  Impl& r = *raster->impl_;
  r.path = path;
  {
    QuietGdalErrors quiet;
    r.dataset.reset(GDALDataset::FromHandle(
        GDALOpenEx(path.c_str(), GDAL_OF_RASTER | GDAL_OF_READONLY, nullptr, nullptr, nullptr)));
    if (!r.dataset) {
      throw BadInput(path, "not a readable raster (" + quiet.LastMessage("unknown format") + ")");
    }
  }
  GDALDataset& ds = *r.dataset;
  if (ds.GetRasterCount() < 1 || ds.GetRasterXSize() < 1 || ds.GetRasterYSize() < 1) {
    throw BadInput(path, "raster has no bands or no pixels");
  }
  {
    QuietGdalErrors quiet;
    if (ds.GetGeoTransform(r.gt.data()) != CE_None) {
      throw BadInput(path,
                     "raster has no geotransform (not georeferenced; a plain image needs a "
                     "world file)");
    }
  }
  if (r.gt[1] * r.gt[5] - r.gt[2] * r.gt[4] == 0.0) {
    throw BadInput(path, "raster geotransform is degenerate");
  }
  if (!GDALInvGeoTransform(r.gt.data(), r.inv_gt.data())) {
    throw BadInput(path, "raster geotransform is not invertible");
  }

  const OGRSpatialReference* ds_srs = ds.GetSpatialRef();
  if (ds_srs && !ds_srs->IsEmpty()) {
    r.srs = *ds_srs;
  } else {
    // JPEG/PNG + world file: GDAL reads the world file, but not always the .prj.
    const std::string prj = FindPrjBeside(path);
    if (prj.empty()) throw BadInput(path, "raster has no CRS (no embedded CRS and no .prj)");
    const std::string text = ReadFileToString(prj);
    QuietGdalErrors quiet;
    if (r.srs.SetFromUserInput(text.c_str()) != OGRERR_NONE || r.srs.IsEmpty()) {
      throw BadInput(prj, "not a readable CRS (" + quiet.LastMessage("bad WKT") + ")");
    }
  }
  r.srs.SetAxisMappingStrategy(OAMS_TRADITIONAL_GIS_ORDER);
  r.wgs84.importFromEPSG(4326);
  r.wgs84.SetAxisMappingStrategy(OAMS_TRADITIONAL_GIS_ORDER);
  {
    QuietGdalErrors quiet;
    r.wgs84_from_crs.reset(OGRCreateCoordinateTransformation(&r.srs, &r.wgs84));
    r.crs_from_wgs84.reset(OGRCreateCoordinateTransformation(&r.wgs84, &r.srs));
    if (!r.wgs84_from_crs || !r.crs_from_wgs84) {
      throw BadInput(path, "raster CRS cannot be transformed to WGS84 (" +
                               quiet.LastMessage("unsupported CRS") + ")");
    }
  }
  r.epsg = EpsgOf(r.srs);

  // Bands: colour from 1-3 (or 1 replicated), alpha from a band flagged alpha.
  const int n = ds.GetRasterCount();
  for (int b = 1; b <= n; ++b) {
    if (ds.GetRasterBand(b)->GetColorInterpretation() == GCI_AlphaBand) {
      r.alpha_band = b;
      break;
    }
  }
  if (n == 2 && r.alpha_band == 0) r.alpha_band = 0;  // grey + something: ignore the second band
  if (n >= 3 && r.alpha_band != 1 && r.alpha_band != 2 && r.alpha_band != 3) {
    r.color_bands = {1, 2, 3};
  } else {
    r.color_bands = {1};
  }
  GDALRasterBand* first = ds.GetRasterBand(r.color_bands[0]);
  int ok = 0;
  const double nd = first->GetNoDataValue(&ok);
  if (ok && std::isfinite(nd)) {
    r.has_nodata = true;
    r.nodata = nd;
  }
  if (first->GetColorInterpretation() == GCI_PaletteIndex && first->GetColorTable() != nullptr) {
    r.paletted = true;
    const GDALColorTable* table = first->GetColorTable();
    r.palette.resize(256, {0, 0, 0, 255});
    for (int i = 0; i < std::min(256, table->GetColorEntryCount()); ++i) {
      GDALColorEntry e;
      table->GetColorEntryAsRGB(i, &e);
      r.palette[i] = {static_cast<uint8_t>(e.c1), static_cast<uint8_t>(e.c2),
                      static_cast<uint8_t>(e.c3), static_cast<uint8_t>(e.c4)};
    }
  }
  if (first->GetRasterDataType() != GDT_Byte && !r.paletted) {
    // 16-bit (or float) imagery: stretch the joint min..max of the colour bands to 0..255.
    QuietGdalErrors quiet;
    double lo = 1e300, hi = -1e300;
    for (int b : r.color_bands) {
      double mm[2] = {0, 0};
      if (ds.GetRasterBand(b)->ComputeRasterMinMax(TRUE, mm) == CE_None) {
        lo = std::min(lo, mm[0]);
        hi = std::max(hi, mm[1]);
      }
    }
    if (hi > lo) {
      r.stretch = true;
      r.stretch_offset = lo;
      r.stretch_gain = 255.0 / (hi - lo);
    }
  }
  return raster;
}

int GeoRaster::Width() const { return impl_->dataset->GetRasterXSize(); }
int GeoRaster::Height() const { return impl_->dataset->GetRasterYSize(); }
int GeoRaster::BandCount() const { return impl_->dataset->GetRasterCount(); }
const std::string& GeoRaster::path() const { return impl_->path; }
int GeoRaster::Epsg() const { return impl_->epsg; }
const GeoTransform& GeoRaster::geo_transform() const { return impl_->gt; }

std::string GeoRaster::CrsWkt() const { return Wkt2Of(impl_->srs); }

RasterWindow GeoRaster::Read(int x0, int y0, int w, int h, int out_w, int out_h) const {
  if (w <= 0 || h <= 0 || out_w <= 0 || out_h <= 0) {
    throw std::invalid_argument("GeoRaster::Read: empty window or output size");
  }
  const Impl& r = *impl_;
  RasterWindow out;
  out.image = ImageU8(out_w, out_h, 3, 0);
  out.mask = ImageU8(out_w, out_h, 1, 0);

  // The part of the output grid whose pixels lie entirely inside the raster.
  const double sx = static_cast<double>(out_w) / w, sy = static_cast<double>(out_h) / h;
  const int W = Width(), H = Height();
  const int ox0 = std::max(0, static_cast<int>(std::ceil((0 - x0) * sx - 1e-9)));
  const int oy0 = std::max(0, static_cast<int>(std::ceil((0 - y0) * sy - 1e-9)));
  const int ox1 = std::min(out_w, static_cast<int>(std::floor((W - x0) * sx + 1e-9)));
  const int oy1 = std::min(out_h, static_cast<int>(std::floor((H - y0) * sy + 1e-9)));
  if (ox1 <= ox0 || oy1 <= oy0) return out;
  const int bw = ox1 - ox0, bh = oy1 - oy0;
  // Its source window, in (possibly fractional) full-resolution pixels.
  const double fx0 = x0 + ox0 / sx, fy0 = y0 + oy0 / sy;
  const double fw = bw / sx, fh = bh / sy;
  const int ix0 = std::clamp(static_cast<int>(std::floor(fx0)), 0, W - 1);
  const int iy0 = std::clamp(static_cast<int>(std::floor(fy0)), 0, H - 1);
  const int ix1 = std::clamp(static_cast<int>(std::ceil(fx0 + fw)), ix0 + 1, W);
  const int iy1 = std::clamp(static_cast<int>(std::ceil(fy0 + fh)), iy0 + 1, H);

  GDALRasterIOExtraArg extra;
  INIT_RASTERIO_EXTRA_ARG(extra);
  extra.eResampleAlg = GRIORA_Average;
  extra.bFloatingPointWindowValidity = TRUE;
  extra.dfXOff = std::max(0.0, fx0);
  extra.dfYOff = std::max(0.0, fy0);
  extra.dfXSize = std::min(fw, W - extra.dfXOff);
  extra.dfYSize = std::min(fh, H - extra.dfYOff);

  const size_t npix = static_cast<size_t>(bw) * bh;
  std::lock_guard<std::mutex> lock(r.mutex);
  QuietGdalErrors quiet;
  auto read_band = [&](int band, GDALDataType type, void* buffer, GDALRIOResampleAlg alg) {
    GDALRasterIOExtraArg e = extra;
    e.eResampleAlg = alg;
    if (r.dataset->GetRasterBand(band)->RasterIO(GF_Read, ix0, iy0, ix1 - ix0, iy1 - iy0, buffer,
                                                 bw, bh, type, 0, 0, &e) != CE_None) {
      throw BadInput(r.path, "read error (" + quiet.LastMessage("RasterIO failed") + ")");
    }
  };

  std::vector<std::vector<float>> channels;
  std::vector<uint8_t> valid(npix, 255);
  if (r.paletted) {
    std::vector<uint8_t> index(npix);
    read_band(r.color_bands[0], GDT_Byte, index.data(), GRIORA_NearestNeighbour);
    channels.assign(3, std::vector<float>(npix));
    for (size_t i = 0; i < npix; ++i) {
      const auto& e = r.palette[index[i]];
      for (int c = 0; c < 3; ++c) channels[c][i] = e[c];
      if (e[3] == 0 || (r.has_nodata && index[i] == r.nodata)) valid[i] = 0;
    }
  } else {
    for (int b : r.color_bands) {
      channels.emplace_back(npix);
      read_band(b, GDT_Float32, channels.back().data(), GRIORA_Average);
    }
    if (r.has_nodata) {
      // GDAL's per-band nodata mask, resampled the same way; a pixel is valid
      // when at least half of its footprint has data.
      std::vector<uint8_t> m(npix);
      GDALRasterIOExtraArg e = extra;
      if (r.dataset->GetRasterBand(r.color_bands[0])
              ->GetMaskBand()
              ->RasterIO(GF_Read, ix0, iy0, ix1 - ix0, iy1 - iy0, m.data(), bw, bh, GDT_Byte, 0, 0,
                         &e) != CE_None) {
        throw BadInput(r.path, "read error (" + quiet.LastMessage("mask read failed") + ")");
      }
      for (size_t i = 0; i < npix; ++i) valid[i] = m[i] >= 128 ? 255 : 0;
    }
  }
  if (r.alpha_band > 0) {
    std::vector<float> a(npix);
    read_band(r.alpha_band, GDT_Float32, a.data(), GRIORA_Average);
    const double alpha_max =
        r.dataset->GetRasterBand(r.alpha_band)->GetRasterDataType() == GDT_UInt16 ? 65535.0 : 255.0;
    for (size_t i = 0; i < npix; ++i) {
      if (a[i] < 0.5 * alpha_max) valid[i] = 0;
    }
  }

  // Rounded half away from zero and clamped to 0..255, row by row.
  const double offset = r.stretch ? r.stretch_offset : 0.0, gain = r.stretch ? r.stretch_gain : 1.0;
  auto to_byte = [&](float v) -> uint8_t {
    const double d = r.stretch ? (v - offset) * gain : v;
    if (!(d > 0)) return 0;
    if (d >= 255) return 255;
    return static_cast<uint8_t>(std::lround(d));
  };
  const int nc = static_cast<int>(channels.size());
  for (int y = 0; y < bh; ++y) {
    const size_t row = static_cast<size_t>(y) * bw;
    uint8_t* px = out.image.Pixel(ox0, oy0 + y);
    uint8_t* mk = out.mask.Pixel(ox0, oy0 + y);
    for (int c = 0; c < 3; ++c) {
      const float* src = channels[nc == 3 ? c : 0].data() + row;
      for (int x = 0; x < bw; ++x) px[3 * x + c] = to_byte(src[x]);
    }
    std::copy_n(valid.data() + row, bw, mk);
  }
  return out;
}

Eigen::Vector2d GeoRaster::CrsFromPixel(const Eigen::Vector2d& pixel) const {
  const GeoTransform& gt = impl_->gt;
  // Pixel centres (contract.md) are GDAL's corner coordinates + 0.5.
  const double col = pixel.x() + 0.5, row = pixel.y() + 0.5;
  return {gt[0] + col * gt[1] + row * gt[2], gt[3] + col * gt[4] + row * gt[5]};
}

Eigen::Vector2d GeoRaster::PixelFromCrs(const Eigen::Vector2d& crs) const {
  const GeoTransform& inv = impl_->inv_gt;
  const double col = inv[0] + crs.x() * inv[1] + crs.y() * inv[2];
  const double row = inv[3] + crs.x() * inv[4] + crs.y() * inv[5];
  return {col - 0.5, row - 0.5};
}

LatLon GeoRaster::Wgs84FromCrs(const Eigen::Vector2d& crs) const {
  double x = crs.x(), y = crs.y();
  std::lock_guard<std::mutex> lock(impl_->mutex);
  QuietGdalErrors quiet;
  if (!impl_->wgs84_from_crs->Transform(1, &x, &y)) {
    throw std::invalid_argument(impl_->path + ": cannot transform CRS point to WGS84 (" +
                                quiet.LastMessage("out of domain") + ")");
  }
  return {y, x};  // traditional GIS order: x = lon, y = lat
}

Eigen::Vector2d GeoRaster::CrsFromWgs84(const LatLon& ll) const {
  double x = ll.lon, y = ll.lat;
  std::lock_guard<std::mutex> lock(impl_->mutex);
  QuietGdalErrors quiet;
  if (!impl_->crs_from_wgs84->Transform(1, &x, &y)) {
    throw std::invalid_argument(impl_->path + ": cannot transform WGS84 point to the raster CRS (" +
                                quiet.LastMessage("out of domain") + ")");
  }
  return {x, y};
}

LatLon GeoRaster::Wgs84FromPixel(const Eigen::Vector2d& pixel) const {
  return Wgs84FromCrs(CrsFromPixel(pixel));
}

double GeoRaster::GroundGsdAt(const Eigen::Vector2d& pixel) const {
  // Geodesic lengths of the pixel's two edges through its centre, on the
  // WGS84 ellipsoid: right for any CRS (Web Mercator, geographic, UTM).
  const GeographicLib::Geodesic& geod = GeographicLib::Geodesic::WGS84();
  auto dist = [&](const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
    const LatLon la = Wgs84FromPixel(a), lb = Wgs84FromPixel(b);
    double s = 0;
    geod.Inverse(la.lat, la.lon, lb.lat, lb.lon, s);
    return s;
  };
  const double dx = dist(pixel - Eigen::Vector2d(0.5, 0), pixel + Eigen::Vector2d(0.5, 0));
  const double dy = dist(pixel - Eigen::Vector2d(0, 0.5), pixel + Eigen::Vector2d(0, 0.5));
  return std::sqrt(dx * dy);
}

bool GeoTiffWriteOptions::IsValid(std::string* error) const {
  if (jpeg_quality < 0 || jpeg_quality > 100) return *error = "jpeg_quality must be 0..100", false;
  if (num_threads < 0) return *error = "num_threads must be >= 0", false;
  return true;
}

void WriteGeoTiff(const std::string& path, const ImageU8& image, const GeoTransform& gt,
                  const std::string& crs, const GeoTiffWriteOptions& options) {
  EnsureGdalRegistered();
  if (image.empty() || image.width <= 0 || image.height <= 0) {
    throw std::invalid_argument("WriteGeoTiff: empty image for " + path);
  }
  if (image.channels != 1 && image.channels != 3 && image.channels != 4) {
    throw std::invalid_argument("WriteGeoTiff: image must have 1, 3 or 4 channels, not " +
                                std::to_string(image.channels));
  }
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument("WriteGeoTiff: " + error);
  OGRSpatialReference srs;
  {
    QuietGdalErrors quiet;
    if (srs.SetFromUserInput(crs.c_str()) != OGRERR_NONE) {
      throw std::invalid_argument("WriteGeoTiff: unknown CRS '" + crs + "'");
    }
  }
  srs.SetAxisMappingStrategy(OAMS_TRADITIONAL_GIS_ORDER);

  QuietGdalErrors quiet;
  GDALDriver* mem_driver = GetGDALDriverManager()->GetDriverByName("MEM");
  GDALDriver* out_driver =
      GetGDALDriverManager()->GetDriverByName(options.cloud_optimized ? "COG" : "GTiff");
  if (!mem_driver || !out_driver) throw std::runtime_error("GDAL lacks the MEM/GTiff/COG driver");

  GDALDatasetUniquePtr mem(
      mem_driver->Create("", image.width, image.height, image.channels, GDT_Byte, nullptr));
  if (!mem) throw std::runtime_error("GDAL MEM dataset: " + quiet.LastMessage("create failed"));
  GeoTransform g = gt;
  mem->SetGeoTransform(g.data());
  mem->SetSpatialRef(&srs);
  const int nc = image.channels;
  if (mem->RasterIO(GF_Write, 0, 0, image.width, image.height,
                    const_cast<uint8_t*>(image.data.data()), image.width, image.height, GDT_Byte,
                    nc, nullptr, nc, static_cast<GSpacing>(image.width) * nc, 1,
                    nullptr) != CE_None) {
    throw std::runtime_error("GDAL MEM write: " + quiet.LastMessage("RasterIO failed"));
  }
  if (nc >= 3) {
    mem->GetRasterBand(1)->SetColorInterpretation(GCI_RedBand);
    mem->GetRasterBand(2)->SetColorInterpretation(GCI_GreenBand);
    mem->GetRasterBand(3)->SetColorInterpretation(GCI_BlueBand);
  } else {
    mem->GetRasterBand(1)->SetColorInterpretation(GCI_GrayIndex);
  }
  if (nc == 4) mem->GetRasterBand(4)->SetColorInterpretation(GCI_AlphaBand);

  CPLStringList co;
  if (options.jpeg_quality > 0) {
    co.SetNameValue("COMPRESS", "JPEG");
    co.SetNameValue(options.cloud_optimized ? "QUALITY" : "JPEG_QUALITY",
                    std::to_string(options.jpeg_quality).c_str());
  } else {
    co.SetNameValue("COMPRESS", "DEFLATE");
    co.SetNameValue("PREDICTOR", "2");
    // The fastest level: a photo barely compresses (the demo's orthophoto 4.21 MB
    // at level 1 against 4.01 MB at GDAL's default 6, for half the CPU).
    co.SetNameValue("ZLEVEL", "1");
  }
  // The tiles compressed on the threads: 0.35 -> 0.23-0.27 s for the demo's
  // export on two cores (most of it the 1.4 x 1.6 kpx orthophoto's DEFLATE).
  co.SetNameValue("NUM_THREADS", std::to_string(EffectiveNumThreads(options.num_threads)).c_str());
  if (options.cloud_optimized) {
    co.SetNameValue("BLOCKSIZE", "512");
    co.SetNameValue("OVERVIEW_RESAMPLING", "AVERAGE");
  } else {
    co.SetNameValue("TILED", "YES");
    if (nc == 4) co.SetNameValue("ALPHA", "YES");
    if (nc >= 3) co.SetNameValue("PHOTOMETRIC", "RGB");
  }

  GDALDataset* source = mem.get();
  GDALDatasetUniquePtr warped;
  if (options.north_up && (gt[2] != 0.0 || gt[4] != 0.0)) {
    // Same CRS, a north-up output grid chosen by GDAL; an alpha band (the
    // 4th) is warped as alpha and marks the area outside the render.
    warped.reset(GDALDataset::FromHandle(GDALAutoCreateWarpedVRT(
        GDALDataset::ToHandle(mem.get()), nullptr, nullptr, GRA_Bilinear, 0.0, nullptr)));
    if (!warped) {
      throw std::runtime_error("GDAL warp to north-up: " + quiet.LastMessage("failed"));
    }
    source = warped.get();
  }

  AtomicOutput out(path);
  {
    GDALDatasetUniquePtr written(out_driver->CreateCopy(out.temp_path().c_str(), source, FALSE,
                                                        co.List(), nullptr, nullptr));
    if (!written) {
      throw BadInput(path, "cannot write GeoTIFF (" + quiet.LastMessage("CreateCopy failed") + ")");
    }
    CPLErrorReset();
    written->FlushCache();
    if (CPLGetLastErrorType() == CE_Failure || CPLGetLastErrorType() == CE_Fatal) {
      throw BadInput(path, "cannot write GeoTIFF (" + quiet.LastMessage("flush failed") + ")");
    }
    // Closed here, before the rename.
  }
  std::error_code ec;
  fs::remove(out.temp_path().string() + ".aux.xml", ec);
  out.Commit();
}

}  // namespace geoalign
