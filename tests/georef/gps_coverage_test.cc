// The satellite raster against the photos' GPS (georef/gps_coverage.h): a
// 1 km UTM raster and positions at known grid offsets from it.
#include "georef/gps_coverage.h"

#include <filesystem>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "core/image.h"
#include "georef/geodesy.h"
#include "tests/expect_bad_input.h"

namespace geoalign {
namespace {

namespace fs = std::filesystem;
using geoalign::testing::ExpectBadInput;

const UtmZone kZone{13, true};
constexpr double kE0 = 500000, kN0 = 4300000;  // the raster's top-left corner
constexpr int kSidePx = 1000;                  // 1 m pixels

class GpsCoverage : public ::testing::Test {
 protected:
  void SetUp() override {
    const fs::path dir = fs::path(GEOALIGN_TEST_TMP_DIR) / "gps_coverage";
    fs::create_directories(dir);
    path_ = (dir / "sat.tif").string();
    WriteGeoTiff(path_, ImageU8(kSidePx, kSidePx, 1, 90), {kE0, 1, 0, kN0, 0, -1}, "EPSG:32613");
    raster_ = GeoRaster::Open(path_);
  }
  // A photo at easting/northing offsets (metres) from the raster's top-left corner.
  static GpsPosition At(const std::string& name, double de, double dn) {
    const Eigen::Vector2d ll = Wgs84FromUtm({kE0 + de, kN0 + dn}, kZone);
    return {name, LatLon{ll.x(), ll.y()}};
  }
  std::string path_;
  std::unique_ptr<GeoRaster> raster_;
};

TEST_F(GpsCoverage, PositionsInsideAreCoveredWithoutAWarning) {
  const std::vector<GpsPosition> p = {At("a", 100, -100), At("b", 900, -900), At("c", 500, -500)};
  const GpsCoverageReport r = MeasureGpsCoverage(*raster_, p);
  EXPECT_TRUE(r.covered);
  EXPECT_EQ(r.num_outside, 0);
  EXPECT_EQ(r.nearest_m, 0.0);
  EXPECT_EQ(CheckRasterCoversGps(*raster_, p), "");
  // No GPS at all (a GPS-less flight): nothing to refuse.
  EXPECT_TRUE(MeasureGpsCoverage(*raster_, {}).covered);
  EXPECT_EQ(CheckRasterCoversGps(*raster_, {}), "");
}

TEST_F(GpsCoverage, AFlightElsewhereIsBadInputSayingHowFar) {
  // 3 km north of the top edge (grid metres; the ground is 1/0.9996 of them).
  const std::vector<GpsPosition> p = {At("near.jpg", 500, 3000), At("far.jpg", 500, 3400)};
  const GpsCoverageReport r = MeasureGpsCoverage(*raster_, p);
  EXPECT_FALSE(r.covered);
  EXPECT_EQ(r.num_outside, 2);
  EXPECT_NEAR(r.nearest_m, 3000 / 0.9996, 3.0);
  EXPECT_NEAR(r.area_distance_m, 3000 / 0.9996, 3.0);
  EXPECT_NEAR(r.farthest_m, 3400 / 0.9996, 3.0);
  EXPECT_EQ(r.nearest_name, "near.jpg");
  ExpectBadInput([&] { CheckRasterCoversGps(*raster_, p); }, path_, "lie 3001 m from the raster");
  ExpectBadInput([&] { CheckRasterCoversGps(*raster_, p); }, path_, "near.jpg");
  // Half a world away (outside what the UTM zone takes): still a distance.
  const std::vector<GpsPosition> antipode = {{"x.jpg", LatLon{-38.8, 75.0}}};
  const GpsCoverageReport a = MeasureGpsCoverage(*raster_, antipode);
  EXPECT_FALSE(a.covered);
  EXPECT_GT(a.nearest_m, 15e6);
  EXPECT_LT(a.nearest_m, 20.1e6);
  ExpectBadInput([&] { CheckRasterCoversGps(*raster_, antipode); }, path_, "km from the raster");
}

TEST_F(GpsCoverage, WithinTheMarginIsCovered) {
  // 300 m and 350 m north of the raster.
  const std::vector<GpsPosition> p = {At("a", 500, 300), At("b", 700, 350)};
  GpsCoverageOptions o;
  EXPECT_TRUE(MeasureGpsCoverage(*raster_, p, o).covered);
  EXPECT_EQ(MeasureGpsCoverage(*raster_, p, o).num_outside, 0);
  o.margin_m = 100;
  const GpsCoverageReport tight = MeasureGpsCoverage(*raster_, p, o);
  EXPECT_FALSE(tight.covered);
  EXPECT_EQ(tight.num_outside, 2);
  EXPECT_NEAR(tight.area_distance_m, 300 / 0.9996, 1.0);
}

TEST_F(GpsCoverage, SomePhotosOutsideAreAWarningNotARefusal) {
  const std::vector<GpsPosition> p = {At("in1.jpg", 200, -200), At("in2.jpg", 800, -800),
                                      At("stray.jpg", 500, 5000)};
  const GpsCoverageReport r = MeasureGpsCoverage(*raster_, p);
  EXPECT_TRUE(r.covered);
  EXPECT_EQ(r.num_outside, 1);
  EXPECT_EQ(r.farthest_name, "stray.jpg");
  const std::string w = CheckRasterCoversGps(*raster_, p);
  EXPECT_NE(w.find(path_), std::string::npos) << w;
  EXPECT_NE(w.find("1 of 3 photos"), std::string::npos) << w;
  EXPECT_NE(w.find("stray.jpg"), std::string::npos) << w;
}

TEST_F(GpsCoverage, AFlightAroundASmallRasterIsCovered) {
  // No photo over the raster, but the flight's area contains it.
  const std::vector<GpsPosition> p = {At("w", -2000, -500), At("e", 3000, -500), At("n", 500, 2000),
                                      At("s", 500, -3000)};
  const GpsCoverageReport r = MeasureGpsCoverage(*raster_, p);
  EXPECT_TRUE(r.covered);
  EXPECT_EQ(r.area_distance_m, 0.0);
  EXPECT_EQ(r.num_outside, 4);
  EXPECT_NE(CheckRasterCoversGps(*raster_, p).find("4 of 4"), std::string::npos);
}

TEST(GpsCoverageOptions, TheMarginMustBeAFiniteNonNegativeDistance) {
  std::string why;
  GpsCoverageOptions o;
  EXPECT_TRUE(o.IsValid(&why));
  for (double bad :
       {-1.0, std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity()}) {
    o.margin_m = bad;
    EXPECT_FALSE(o.IsValid(&why)) << bad;
  }
}

}  // namespace
}  // namespace geoalign
