#include "georef/raster.h"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include <GeographicLib/Geodesic.hpp>
#include <gtest/gtest.h>

#include "core/error.h"
#include "core/file_util.h"
#include "georef/geodesy.h"

namespace geoalign {
namespace {

namespace fs = std::filesystem;

fs::path TmpDir(const std::string& name) {
  const fs::path dir = fs::path(GEOALIGN_TEST_TMP_DIR) / ("raster_" + name);
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

fs::path SharedData() { return fs::path(GEOALIGN_SHARED_DATA_DIR); }

#define SKIP_WITHOUT_SHARED_DATA(rel)                                      \
  if (!fs::exists(SharedData() / (rel))) {                                 \
    GTEST_SKIP() << "shared test data " << (SharedData() / (rel)).string() \
                 << " is absent (a fresh clone has no ../shared/data)";    \
  }

double GroundDistance(double lat1, double lon1, double lat2, double lon2) {
  double s = 0;
  GeographicLib::Geodesic::WGS84().Inverse(lat1, lon1, lat2, lon2, s);
  return s;
}

double Dms(int d, int m, double s) { return d + m / 60.0 + s / 3600.0; }

// A little BMP writer (24-bit, bottom-up rows) for plain images with a world file.
void WriteBmp(const fs::path& path, const ImageU8& rgb) {
  const int row = (rgb.width * 3 + 3) & ~3;
  const uint32_t size = 54 + row * rgb.height;
  std::string b(size, '\0');
  auto put32 = [&](int off, uint32_t v) {
    for (int i = 0; i < 4; ++i) b[off + i] = static_cast<char>((v >> (8 * i)) & 0xff);
  };
  auto put16 = [&](int off, uint16_t v) {
    b[off] = static_cast<char>(v & 0xff);
    b[off + 1] = static_cast<char>(v >> 8);
  };
  b[0] = 'B';
  b[1] = 'M';
  put32(2, size);
  put32(10, 54);
  put32(14, 40);
  put32(18, rgb.width);
  put32(22, rgb.height);
  put16(26, 1);
  put16(28, 24);
  put32(34, row * rgb.height);
  for (int y = 0; y < rgb.height; ++y) {
    for (int x = 0; x < rgb.width; ++x) {
      const uint8_t* p = rgb.Pixel(x, y);
      const size_t o = 54 + static_cast<size_t>(rgb.height - 1 - y) * row + x * 3;
      b[o] = static_cast<char>(p[2]);
      b[o + 1] = static_cast<char>(p[1]);
      b[o + 2] = static_cast<char>(p[0]);
    }
  }
  WriteFileAtomic(path, b);
}

ImageU8 Gradient(int w, int h, int channels) {
  ImageU8 im(w, h, channels);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      uint8_t* p = im.Pixel(x, y);
      p[0] = static_cast<uint8_t>(x * 4);
      if (channels >= 3) {
        p[1] = static_cast<uint8_t>(y * 4);
        p[2] = 100;
      }
      if (channels == 4) p[3] = 255;
    }
  }
  return im;
}

void ExpectBadInputNaming(const std::string& path, const std::string& fragment) {
  try {
    GeoRaster::Open(path);
    FAIL() << "expected BadInput for " << path;
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kBadInput);
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
  }
}

// The same ground point, written as GeoTIFFs in EPSG:4326, EPSG:3857 and its
// UTM zone, at a fractional pixel; each raster must map that pixel back to the
// same latitude/longitude within 1 cm. The CRS coordinates of the point are
// computed independently of GDAL (GeographicLib, the spherical Web Mercator
// formulas).
TEST(GeoRaster, SameGroundPointInThreeCrsWithin1cm) {
  const fs::path dir = TmpDir("three_crs");
  const double lat = 60.403962, lon = 22.460441;
  const Eigen::Vector2d pixel(10.25, 20.75);
  const ImageU8 image = Gradient(48, 40, 3);

  struct Case {
    std::string crs;
    int epsg;
    Eigen::Vector2d point;  // the ground point in the CRS
    double pixel_size;
  };
  const double R = 6378137.0;
  const Eigen::Vector2d merc(R * lon * M_PI / 180,
                             R * std::log(std::tan(M_PI / 4 + lat * M_PI / 360)));
  const UtmZone zone = UtmZoneFor(lat, lon);
  ASSERT_EQ(zone.Epsg(), 32634);
  const Case cases[] = {
      {"EPSG:4326", 4326, {lon, lat}, 2.5e-6},
      {"EPSG:3857", 3857, merc, 0.6},
      {"EPSG:32634", 32634, UtmFromWgs84(lat, lon, zone), 0.3},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.crs);
    // Pixel centre (i, j) sits at corner coordinate (i + 0.5, j + 0.5).
    const GeoTransform gt = {c.point.x() - (pixel.x() + 0.5) * c.pixel_size,
                             c.pixel_size,
                             0,
                             c.point.y() + (pixel.y() + 0.5) * c.pixel_size,
                             0,
                             -c.pixel_size};
    const fs::path path = dir / ("p_" + std::to_string(c.epsg) + ".tif");
    WriteGeoTiff(path.string(), image, gt, c.crs);
    const auto raster = GeoRaster::Open(path.string());
    EXPECT_EQ(raster->Epsg(), c.epsg);
    EXPECT_EQ(raster->Width(), 48);
    EXPECT_EQ(raster->Height(), 40);
    const Eigen::Vector2d crs = raster->CrsFromPixel(pixel);
    EXPECT_NEAR(crs.x(), c.point.x(), 1e-9 * std::max(1.0, std::abs(c.point.x())));
    EXPECT_NEAR(crs.y(), c.point.y(), 1e-9 * std::max(1.0, std::abs(c.point.y())));
    const LatLon ll = raster->Wgs84FromPixel(pixel);
    EXPECT_LT(GroundDistance(ll.lat, ll.lon, lat, lon), 0.01);
    const Eigen::Vector2d back = raster->PixelFromCrs(raster->CrsFromWgs84({lat, lon}));
    EXPECT_LT((back - pixel).norm(), 1e-5);
  }
}

TEST(GeoRaster, GroundGsdCorrectsWebMercatorByCosLatitude) {
  const fs::path dir = TmpDir("gsd");
  const double lat = 38.985, lon = -107.886;
  const double R = 6378137.0;
  const Eigen::Vector2d merc(R * lon * M_PI / 180,
                             R * std::log(std::tan(M_PI / 4 + lat * M_PI / 360)));
  const GeoTransform gt = {merc.x() - 16 * 0.6, 0.6, 0, merc.y() + 16 * 0.6, 0, -0.6};
  WriteGeoTiff((dir / "m.tif").string(), Gradient(32, 32, 3), gt, "EPSG:3857");
  const auto raster = GeoRaster::Open((dir / "m.tif").string());
  const double gsd = raster->GroundGsdAt({15.5, 15.5});
  EXPECT_NEAR(gsd, 0.6 * MercatorGroundScale(lat), 0.6 * 0.002);  // within the ellipsoid's 0.13%
  EXPECT_NEAR(gsd, 0.4668, 0.001);
}

TEST(GeoRaster, CornersMatchGdalinfoOnRealWebMercatorImage) {
  SKIP_WITHOUT_SHARED_DATA("sat_colorado_z18/colorado_z18.tif");
  const auto raster =
      GeoRaster::Open((SharedData() / "sat_colorado_z18/colorado_z18.tif").string());
  EXPECT_EQ(raster->Epsg(), 3857);
  EXPECT_EQ(raster->Width(), 2560);
  EXPECT_EQ(raster->BandCount(), 3);
  // gdalinfo's corners are pixel corners: our pixel (-0.5, -0.5) and (W-0.5, H-0.5).
  const Eigen::Vector2d ul = raster->CrsFromPixel({-0.5, -0.5});
  EXPECT_NEAR(ul.x(), -12010397.380, 1e-3);
  EXPECT_NEAR(ul.y(), 4720292.245, 1e-3);
  const Eigen::Vector2d lr = raster->CrsFromPixel({2559.5, 2559.5});
  EXPECT_NEAR(lr.x(), -12008868.640, 1e-3);
  EXPECT_NEAR(lr.y(), 4718763.504, 1e-3);
  const LatLon ll_ul = raster->Wgs84FromPixel({-0.5, -0.5});
  EXPECT_NEAR(ll_ul.lat, Dms(38, 59, 25.33), 0.006 / 3600);
  EXPECT_NEAR(ll_ul.lon, -Dms(107, 53, 28.45), 0.006 / 3600);
  const LatLon ll_c = raster->Wgs84FromPixel({1279.5, 1279.5});
  EXPECT_NEAR(ll_c.lat, Dms(38, 59, 6.12), 0.006 / 3600);
  EXPECT_NEAR(ll_c.lon, -Dms(107, 53, 3.73), 0.006 / 3600);
  EXPECT_NEAR(raster->GroundGsdAt({1279.5, 1279.5}), 0.4644, 0.001);  // README: ~0.464 m
  // A resampled read of the whole image.
  const RasterWindow win = raster->Read(0, 0, 2560, 2560, 256, 256);
  EXPECT_EQ(win.image.width, 256);
  EXPECT_EQ(win.image.channels, 3);
}

TEST(GeoRaster, CornersMatchGdalinfoOnRealUtmImageWithNodata) {
  SKIP_WITHOUT_SHARED_DATA("naip_minnesota/naip_20090818.tif");
  const auto raster = GeoRaster::Open((SharedData() / "naip_minnesota/naip_20090818.tif").string());
  EXPECT_EQ(raster->Epsg(), 26914);
  EXPECT_EQ(raster->BandCount(), 4);
  const Eigen::Vector2d ul = raster->CrsFromPixel({-0.5, -0.5});
  EXPECT_NEAR(ul.x(), 485900.0, 1e-6);
  EXPECT_NEAR(ul.y(), 5209247.0, 1e-6);
  // gdalinfo: Lower Right (490570.000, 5205627.000) (99d 7'26.57"W, 47d 0'14.75"N), NAD83.
  const LatLon lr = raster->Wgs84FromPixel({raster->Width() - 0.5, raster->Height() - 0.5});
  EXPECT_NEAR(lr.lat, Dms(47, 0, 14.75), 2e-5);  // NAD83 -> WGS84 may shift ~1 m
  EXPECT_NEAR(lr.lon, -Dms(99, 7, 26.57), 2e-5);
  EXPECT_NEAR(raster->GroundGsdAt({100, 100}), 5.0 / 0.9996, 0.01);
  const RasterWindow win = raster->Read(0, 0, 512, 512, 128, 128);
  EXPECT_EQ(win.mask.width, 128);
}

TEST(GeoRaster, ResampledWindowAveragesAndMasksAlphaAndOutside) {
  const fs::path dir = TmpDir("read");
  ImageU8 im(8, 8, 4);
  for (int y = 0; y < 8; ++y) {
    for (int x = 0; x < 8; ++x) {
      uint8_t* p = im.Pixel(x, y);
      p[0] = static_cast<uint8_t>((x % 2) ? 200 : 100);  // averages to 150 over 2x2
      p[1] = static_cast<uint8_t>(y < 4 ? 10 : 50);
      p[2] = 7;
      p[3] = (x >= 6) ? 0 : 255;  // the right two columns have no data
    }
  }
  WriteGeoTiff((dir / "a.tif").string(), im, {500000, 1, 0, 6000000, 0, -1}, "EPSG:32634");
  const auto raster = GeoRaster::Open((dir / "a.tif").string());
  const RasterWindow half = raster->Read(0, 0, 8, 8, 4, 4);
  ASSERT_EQ(half.image.width, 4);
  ASSERT_EQ(half.mask.width, 4);
  EXPECT_NEAR(half.image.Pixel(0, 0)[0], 150, 1);
  EXPECT_EQ(half.image.Pixel(0, 0)[1], 10);
  EXPECT_EQ(half.image.Pixel(0, 3)[1], 50);
  EXPECT_EQ(half.image.Pixel(1, 1)[2], 7);
  EXPECT_EQ(*half.mask.Pixel(0, 0), 255);
  EXPECT_EQ(*half.mask.Pixel(2, 2), 255);
  EXPECT_EQ(*half.mask.Pixel(3, 0), 0);  // alpha 0
  // A window hanging off the top-left: the outside is masked, the inside read.
  const RasterWindow off = raster->Read(-4, -4, 8, 8, 8, 8);
  EXPECT_EQ(*off.mask.Pixel(0, 0), 0);
  EXPECT_EQ(*off.mask.Pixel(3, 3), 0);
  EXPECT_EQ(*off.mask.Pixel(4, 4), 255);
  EXPECT_EQ(off.image.Pixel(5, 4)[0], 200);  // raster pixel (1, 0)
  // Entirely outside.
  const RasterWindow none = raster->Read(100, 100, 4, 4, 2, 2);
  EXPECT_EQ(*none.mask.Pixel(1, 1), 0);
}

TEST(GeoRaster, GreyIsReplicatedToRgb) {
  const fs::path dir = TmpDir("grey");
  WriteGeoTiff((dir / "g.tif").string(), Gradient(16, 16, 1), {0, 1, 0, 16, 0, -1}, "EPSG:32634");
  const auto raster = GeoRaster::Open((dir / "g.tif").string());
  const RasterWindow w = raster->Read(0, 0, 16, 16, 16, 16);
  EXPECT_EQ(w.image.channels, 3);
  EXPECT_EQ(w.image.Pixel(3, 0)[0], 12);
  EXPECT_EQ(w.image.Pixel(3, 0)[2], 12);
}

TEST(GeoRaster, PlainImageWithWorldFileAndPrj) {
  const fs::path dir = TmpDir("world");
  const fs::path bmp = dir / "plain.bmp";
  WriteBmp(bmp, Gradient(20, 10, 3));
  // World file: pixel size, rotations, then the centre of the top-left pixel.
  WriteFileAtomic(dir / "plain.wld", "0.5\n0\n0\n-0.5\n300000.25\n6700000.25\n");
  WriteFileAtomic(dir / "plain.prj",
                  "PROJCS[\"WGS_1984_UTM_Zone_34N\",GEOGCS[\"GCS_WGS_1984\",DATUM[\"D_WGS_1984\","
                  "SPHEROID[\"WGS_1984\",6378137.0,298.257223563]],PRIMEM[\"Greenwich\",0.0],"
                  "UNIT[\"Degree\",0.0174532925199433]],PROJECTION[\"Transverse_Mercator\"],"
                  "PARAMETER[\"False_Easting\",500000.0],PARAMETER[\"False_Northing\",0.0],"
                  "PARAMETER[\"Central_Meridian\",21.0],PARAMETER[\"Scale_Factor\",0.9996],"
                  "PARAMETER[\"Latitude_Of_Origin\",0.0],UNIT[\"Meter\",1.0]]");
  const auto raster = GeoRaster::Open(bmp.string());
  EXPECT_EQ(raster->Epsg(), 32634);
  const Eigen::Vector2d c = raster->CrsFromPixel({0, 0});
  EXPECT_NEAR(c.x(), 300000.25, 1e-9);
  EXPECT_NEAR(c.y(), 6700000.25, 1e-9);
  const Eigen::Vector2d ll = Wgs84FromUtm(raster->CrsFromPixel({3, 4}), {34, true});
  const LatLon got = raster->Wgs84FromPixel({3, 4});
  EXPECT_LT(GroundDistance(got.lat, got.lon, ll.x(), ll.y()), 0.01);
  const RasterWindow w = raster->Read(0, 0, 20, 10, 20, 10);
  EXPECT_EQ(w.image.Pixel(2, 3)[0], 8);
  EXPECT_EQ(w.image.Pixel(2, 3)[1], 12);
  EXPECT_TRUE(w.mask.empty() || *w.mask.Pixel(2, 3) == 255);
}

TEST(GeoRaster, BadRastersThrowBadInputNamingTheFile) {
  const fs::path dir = TmpDir("bad");
  ExpectBadInputNaming((dir / "missing.tif").string(), "not found");
  WriteFileAtomic(dir / "corrupt.tif", std::string("II*\0this is not a tiff at all", 30));
  ExpectBadInputNaming((dir / "corrupt.tif").string(), "not a readable raster");
  WriteFileAtomic(dir / "garbage.png", "hello");
  ExpectBadInputNaming((dir / "garbage.png").string(), "not a readable raster");
  // A plain image: no geotransform.
  WriteBmp(dir / "plain.bmp", Gradient(4, 4, 3));
  ExpectBadInputNaming((dir / "plain.bmp").string(), "no geotransform");
  // A world file but no CRS.
  WriteBmp(dir / "nocrs.bmp", Gradient(4, 4, 3));
  WriteFileAtomic(dir / "nocrs.wld", "1\n0\n0\n-1\n10\n10\n");
  ExpectBadInputNaming((dir / "nocrs.bmp").string(), "no CRS");
  ExpectBadInputNaming(dir.string(), "folder");
}

TEST(WriteGeoTiff, CloudOptimizedAndJpegVariantsRoundTrip) {
  const fs::path dir = TmpDir("write");
  const GeoTransform gt = {22.46, 1e-5, 0, 60.4, 0, -1e-5};
  GeoTiffWriteOptions cog;
  cog.cloud_optimized = true;
  WriteGeoTiff((dir / "cog.tif").string(), Gradient(600, 520, 4), gt, "EPSG:4326", cog);
  GeoTiffWriteOptions jpeg;
  jpeg.jpeg_quality = 90;
  WriteGeoTiff((dir / "jpeg.tif").string(), Gradient(64, 64, 3), gt, "EPSG:4326", jpeg);
  for (const char* name : {"cog.tif", "jpeg.tif"}) {
    const auto raster = GeoRaster::Open((dir / name).string());
    EXPECT_EQ(raster->Epsg(), 4326);
    for (int i = 0; i < 6; ++i) EXPECT_DOUBLE_EQ(raster->geo_transform()[i], gt[i]);
  }
  // Nothing but the outputs is left behind (atomic write).
  int n = 0;
  for (const auto& e : fs::directory_iterator(dir)) {
    (void)e;
    ++n;
  }
  EXPECT_EQ(n, 2);
  EXPECT_THROW(WriteGeoTiff((dir / "x.tif").string(), ImageU8(4, 4, 2), gt, "EPSG:4326"),
               std::invalid_argument);
  EXPECT_THROW(WriteGeoTiff((dir / "x.tif").string(), ImageU8(4, 4, 3), gt, "EPSG:999999"),
               std::invalid_argument);
}

}  // namespace
}  // namespace geoalign
