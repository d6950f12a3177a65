// The DEM as vertical reference: heights read back, vertical datums turned
// into ellipsoidal heights through PROJ (checked against NGA's published
// EGM96 geoid heights), and the ground height a DEM gives ComputeGeoref.
#include "georef/dem.h"

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>

#include <gtest/gtest.h>

#include "core/error.h"
#include "georef/geodesy.h"
#include "georef/georef.h"
#include "tests/georef/synthetic_georef.h"

namespace geoalign {
namespace {

namespace fs = std::filesystem;

fs::path TmpDir(const std::string& name) {
  const fs::path dir = fs::path(GEOALIGN_TEST_TMP_DIR) / ("dem_" + name);
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

// A Float32 GeoTIFF DEM of n x n posts (spacing `cell`, lower-left corner
// (x0, y0) in `srs`) with heights height(x, y) at the post centres, made
// through an ASCII grid and gdal_translate (GDAL's own writer, a separate path
// from the reader under test).
std::string WriteDem(const fs::path& dir, const std::string& name, const std::string& srs,
                     double x0, double y0, double cell, int n,
                     const std::function<double(double, double)>& height,
                     const std::string& nodata_cell = "") {
  const fs::path asc = dir / (name + ".asc");
  {
    std::ofstream f(asc);
    f.precision(12);
    f << "ncols " << n << "\nnrows " << n << "\nxllcorner " << x0 << "\nyllcorner " << y0
      << "\ncellsize " << cell << "\nNODATA_value -9999\n";
    for (int r = 0; r < n; ++r) {
      for (int c = 0; c < n; ++c) {
        const double x = x0 + (c + 0.5) * cell, y = y0 + (n - r - 0.5) * cell;
        if (!nodata_cell.empty() && r == 0 && c == 0)
          f << "-9999 ";
        else
          f << height(x, y) << ' ';
      }
      f << '\n';
    }
  }
  const fs::path tif = dir / (name + ".tif");
  const std::string cmd = "gdal_translate -q -ot Float32 -a_srs " + srs + " '" + asc.string() +
                          "' '" + tif.string() + "'";
  EXPECT_EQ(std::system(cmd.c_str()), 0) << cmd;
  return tif.string();
}

TEST(DemRaster, Egm96HeightsBecomeEllipsoidalAtNgaReferencePoints) {
  // NGA's EGM96 test values (geoid height N at lat, lon): the ellipsoidal
  // height of a point at orthometric height 0 is N. PROJ's 15' grid
  // (egm96_15.gtx in proj-data) interpolates them to within a few cm.
  struct Ref {
    double lat, lon, n;
  };
  const Ref refs[] = {{38.6281550, 269.7791550 - 360, -31.628},
                      {-14.6212170, 305.0211140 - 360, -2.969},
                      {46.8743190, 102.4487290, -43.575}};
  const fs::path dir = TmpDir("egm96");
  int k = 0;
  for (const Ref& r : refs) {
    SCOPED_TRACE(r.lat);
    const std::string tif = WriteDem(dir, "zero" + std::to_string(k++), "EPSG:4326", r.lon - 0.05,
                                     r.lat - 0.05, 0.01, 10, [](double, double) { return 0.0; });
    DemOptions o;
    o.vertical = "EPSG:5773";
    const auto dem = DemRaster::Open(tif, o);
    EXPECT_FALSE(dem->assumed_datum());
    const auto h = dem->EllipsoidalHeightAt(r.lat, r.lon);
    ASSERT_TRUE(h.has_value());
    EXPECT_NEAR(*h, r.n, 0.1);
  }
}

TEST(DemRaster, BilinearOnAPlaneInUtmWithEllipsoidalHeights) {
  const fs::path dir = TmpDir("plane");
  const Eigen::Vector2d utm0 = UtmFromWgs84(38.985, -107.886, {13, true});
  auto plane = [&](double x, double y) {
    return 2500 + 0.05 * (x - utm0.x()) - 0.02 * (y - utm0.y());
  };
  const std::string tif =
      WriteDem(dir, "plane", "EPSG:32613", utm0.x() - 500, utm0.y() - 500, 10, 100, plane);
  DemOptions o;
  o.vertical = "ellipsoid";
  const auto dem = DemRaster::Open(tif, o);
  EXPECT_EQ(dem->vertical_datum(), "WGS84 ellipsoid");
  for (const auto& [de, dn] : {std::pair{0.0, 0.0}, {123.4, -56.7}, {-311.0, 402.5}}) {
    const Eigen::Vector2d ll =
        Wgs84FromUtm(Eigen::Vector2d(utm0.x() + de, utm0.y() + dn), {13, true});
    const auto h = dem->EllipsoidalHeightAt(ll.x(), ll.y());
    ASSERT_TRUE(h.has_value());
    EXPECT_NEAR(*h, plane(utm0.x() + de, utm0.y() + dn), 1e-3);  // Float32 posts near 2500 m
  }
  // Outside the DEM: no height.
  const Eigen::Vector2d far = Wgs84FromUtm(Eigen::Vector2d(utm0.x() + 900, utm0.y()), {13, true});
  EXPECT_FALSE(dem->EllipsoidalHeightAt(far.x(), far.y()).has_value());
}

TEST(DemRaster, CompoundCrsUsesItsOwnVerticalDatumAndAutoAssumesEgm96) {
  const fs::path dir = TmpDir("compound");
  const Eigen::Vector2d utm0 = UtmFromWgs84(38.985, -107.886, {13, true});
  auto flat = [](double, double) { return 2500.0; };
  const std::string compound =
      WriteDem(dir, "compound", "EPSG:32613+5773", utm0.x() - 500, utm0.y() - 500, 10, 100, flat);
  const std::string plain =
      WriteDem(dir, "plain", "EPSG:32613", utm0.x() - 500, utm0.y() - 500, 10, 100, flat);
  DemOptions ellipsoid;
  ellipsoid.vertical = "ellipsoid";  // ignored: the file's own vertical CRS wins
  const auto a = DemRaster::Open(compound, ellipsoid);
  const auto b = DemRaster::Open(plain);  // auto: EGM96 assumed
  EXPECT_FALSE(a->assumed_datum());
  EXPECT_TRUE(b->assumed_datum());
  EXPECT_NE(a->vertical_datum().find("5773"), std::string::npos);
  const auto ha = a->EllipsoidalHeightAt(38.985, -107.886);
  const auto hb = b->EllipsoidalHeightAt(38.985, -107.886);
  ASSERT_TRUE(ha && hb);
  EXPECT_NEAR(*ha, *hb, 1e-6);
  // The geoid is about 15-20 m below the ellipsoid in western Colorado.
  EXPECT_LT(*ha - 2500.0, -10.0);
  EXPECT_GT(*ha - 2500.0, -25.0);
}

TEST(DemRaster, NodataAndBadFilesAreClear) {
  const fs::path dir = TmpDir("bad");
  const Eigen::Vector2d utm0 = UtmFromWgs84(38.985, -107.886, {13, true});
  const std::string tif = WriteDem(
      dir, "holes", "EPSG:32613", utm0.x(), utm0.y(), 10, 10, [](double, double) { return 100.0; },
      "corner");
  DemOptions o;
  o.vertical = "ellipsoid";
  const auto dem = DemRaster::Open(tif, o);
  // The top-left post is nodata: no height next to it, a height elsewhere.
  const Eigen::Vector2d near_hole =
      Wgs84FromUtm(Eigen::Vector2d(utm0.x() + 3, utm0.y() + 97), {13, true});
  const Eigen::Vector2d middle =
      Wgs84FromUtm(Eigen::Vector2d(utm0.x() + 50, utm0.y() + 50), {13, true});
  EXPECT_FALSE(dem->EllipsoidalHeightAt(near_hole.x(), near_hole.y()).has_value());
  EXPECT_NEAR(*dem->EllipsoidalHeightAt(middle.x(), middle.y()), 100.0, 1e-6);

  auto ExpectBadInput = [](const std::string& path, const std::string& words, DemOptions opt = {}) {
    try {
      DemRaster::Open(path, opt);
      ADD_FAILURE() << "no error for " << path;
    } catch (const Error& e) {
      EXPECT_EQ(e.code(), ExitCode::kBadInput) << e.what();
      EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(words), std::string::npos) << e.what();
    }
  };
  ExpectBadInput((dir / "missing.tif").string(), "not found");
  const fs::path junk = dir / "junk.tif";
  std::ofstream(junk) << "not a raster";
  ExpectBadInput(junk.string(), "not a raster");
  const fs::path rgb = dir / "rgb.tif";
  WriteGeoTiff(rgb.string(), ImageU8(8, 8, 3, 7), {utm0.x(), 1, 0, utm0.y(), 0, -1}, "EPSG:32613");
  ExpectBadInput(rgb.string(), "3 bands");
  DemOptions not_vertical;
  not_vertical.vertical = "EPSG:4326";
  ExpectBadInput(tif, "not a vertical CRS", not_vertical);
  // EGM2008 needs a grid proj-data does not ship: refused, not passed through.
  if (!fs::exists("/usr/share/proj/us_nga_egm08_25.tif")) {
    DemOptions egm2008;
    egm2008.vertical = "EPSG:3855";
    ExpectBadInput(tif, "geoid grid", egm2008);
  }
  DemOptions bad;
  bad.vertical = "geoid";
  EXPECT_FALSE(bad.IsValid(nullptr));
}

TEST(ComputeGeoref, DemGivesTheGroundHeightUnderTheRender) {
  const fs::path dir = TmpDir("georef");
  const testing_georef::SyntheticGeoref s = testing_georef::MakeSyntheticGeoref(dir);
  // A sloping DEM in UTM with ellipsoidal heights, s.h0 at the ENU origin: a
  // linear ground has its median under the (symmetric) render grid at the
  // render centre, which the synthetic chain puts at leveled (5, -3).
  const LocalEnu truth = s.TrueEnu();
  const Eigen::Vector3d centre_llh = s.TrueWgs84FromLeveled({5, -3, 0});
  const Eigen::Vector2d c = UtmFromWgs84(centre_llh.x(), centre_llh.y(), {13, true});
  auto slope = [&](double x, double y) { return s.h0 + 0.03 * (x - c.x()) + 0.01 * (y - c.y()); };
  DemOptions o;
  o.vertical = "ellipsoid";
  GeorefInputs in = InputsOf(s);
  in.dem = DemRaster::Open(
      WriteDem(dir, "slope", "EPSG:32613", c.x() - 1000, c.y() - 1000, 5, 400, slope), o);
  const auto satellite = GeoRaster::Open(s.satellite_tif);
  const GeorefResult g = ComputeGeoref(in, *satellite);
  EXPECT_EQ(g.vertical_reference, "dem");
  EXPECT_NEAR(g.ground_height_m, s.h0, 0.02);
  EXPECT_EQ(g.dem_samples, 81);
  EXPECT_GT(g.dem_height_p90_m - g.dem_height_p10_m, 2.0);  // the slope is seen
  for (size_t i = 0; i < s.images_in_model.size(); ++i) {
    const Eigen::Vector3d llh = g.Wgs84FromModel(CameraCenter(s.images_in_model[i]));
    const Eigen::Vector3d got = truth.EnuFromWgs84(llh.x(), llh.y(), llh.z());
    EXPECT_LT((got - s.camera_centers_enu[i]).norm(), 0.05) << s.images_in_model[i].name;
  }
  // georef.json keeps the DEM's figures.
  const GeorefResult back = GeorefResultFromJson(GeorefJsonFromResult(g));
  EXPECT_EQ(back.vertical_reference, "dem");
  EXPECT_EQ(back.dem_path, in.dem->path());
  EXPECT_EQ(back.dem_samples, 81);

  // A DEM of another place does not cover the render: BadInput naming it.
  const Eigen::Vector2d far = c + Eigen::Vector2d(20000, 0);
  in.dem = DemRaster::Open(WriteDem(dir, "far", "EPSG:32613", far.x(), far.y(), 5, 50, slope), o);
  try {
    ComputeGeoref(in, *satellite);
    ADD_FAILURE() << "a DEM elsewhere was used";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kBadInput);
    EXPECT_NE(std::string(e.what()).find("far.tif"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("covers 0 of 81"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace geoalign
