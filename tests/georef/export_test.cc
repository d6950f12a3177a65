#include "georef/export.h"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <sstream>

#include <gtest/gtest.h>

#include "core/error.h"
#include "core/file_util.h"
#include "core/ply_io.h"
#include "georef/apply.h"
#include "tests/georef/synthetic_georef.h"

namespace geoalign {
namespace {

namespace fs = std::filesystem;
using testing_georef::MakeSyntheticGeoref;
using testing_georef::SyntheticGeoref;

struct Fixture {
  SyntheticGeoref s;
  GeorefResult g;
};

Fixture Make(const std::string& name) {
  const fs::path dir = fs::path(GEOALIGN_TEST_TMP_DIR) / ("export_" + name);
  fs::remove_all(dir);
  Fixture f{MakeSyntheticGeoref(dir), {}};
  GeorefOptions options;
  options.ground_height_m = f.s.h0;
  f.g = ComputeGeoref(InputsOf(f.s), *GeoRaster::Open(f.s.satellite_tif), options);
  return f;
}

double AngleDiffDeg(double a, double b) { return std::abs(std::remainder(a - b, 360.0)); }

TEST(CameraYawDeg, NadirUpDirectionAndObliqueLookDirection) {
  using testing_georef::CamFromEnu;
  EXPECT_NEAR(CameraYawDeg(CamFromEnu({0, 0, 50}, 0, 0)), 0.0, 1e-9);
  EXPECT_NEAR(CameraYawDeg(CamFromEnu({0, 0, 50}, 90, 0)), 90.0, 1e-9);
  EXPECT_NEAR(CameraYawDeg(CamFromEnu({0, 0, 50}, 250, 0)), 250.0, 1e-9);
  EXPECT_NEAR(CameraYawDeg(CamFromEnu({0, 0, 50}, 135, 60)), 135.0, 1e-9);
  EXPECT_NEAR(CameraYawDeg(CamFromEnu({0, 0, 50}, 300, 90)), 300.0, 1e-9);  // horizontal
}

TEST(GeolocateCameras, CsvHeaderRowsAndValues) {
  const Fixture f = Make("csv");
  const std::vector<GeolocatedCamera> cams = GeolocateCameras(f.s.images_in_model, f.g);
  ASSERT_EQ(cams.size(), 9u);
  for (size_t i = 0; i < cams.size(); ++i) {
    const Eigen::Vector3d t = f.s.TrueEnu().Wgs84FromEnu(f.s.camera_centers_enu[i]);
    const Eigen::Vector3d got = f.s.TrueEnu().EnuFromWgs84(cams[i].lat, cams[i].lon, cams[i].alt_m);
    EXPECT_LT((got - f.s.camera_centers_enu[i]).norm(), 0.05);
    EXPECT_NEAR(cams[i].alt_m, t.z(), 0.05);
    EXPECT_LT(AngleDiffDeg(cams[i].yaw_deg, f.s.camera_yaw_deg[i]), 0.05) << cams[i].image;
  }
  const std::string path = (f.s.dir / "outputs/cameras.csv").string();
  WriteCamerasCsv(path, cams);
  std::istringstream in(ReadFileToString(path));
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line, "image,lat,lon,alt_m,yaw_deg,sigma_m,source");
  int rows = 0;
  while (std::getline(in, line)) {
    if (rows == 0) {
      double lat, lon, alt, yaw;
      char name[64];
      ASSERT_EQ(std::sscanf(line.c_str(), "%63[^,],%lf,%lf,%lf,%lf", name, &lat, &lon, &alt, &yaw),
                5);
      EXPECT_EQ(std::string(name), "IMG_0.JPG");
      EXPECT_NEAR(lat, cams[0].lat, 1e-8);
      EXPECT_NEAR(lon, cams[0].lon, 1e-8);
      EXPECT_NEAR(yaw, cams[0].yaw_deg, 1e-3);
    }
    ++rows;
  }
  EXPECT_EQ(rows, 9);
}

// The one reader of cameras.csv reads back what the writer wrote (a quoted
// name, the source column), a file from before sigma_m and source, and names
// the file of a malformed one.
TEST(ReadCamerasCsv, RoundTripsOldFilesAndRefusesMalformedOnes) {
  const Fixture f = Make("csv_read");
  std::vector<GeolocatedCamera> cams = GeolocateCameras(f.s.images_in_model, f.g);
  ASSERT_GE(cams.size(), 2u);
  cams[1].image = "flight 2, \"north\".jpg";
  cams[1].source = "photo";
  const std::string path = (f.s.dir / "outputs/cameras_rt.csv").string();
  WriteCamerasCsv(path, cams);
  const std::vector<GeolocatedCamera> back = ReadCamerasCsv(path);
  ASSERT_EQ(back.size(), cams.size());
  for (size_t i = 0; i < cams.size(); ++i) {
    EXPECT_EQ(back[i].image, cams[i].image);
    EXPECT_EQ(back[i].source, i == 1 ? "photo" : "sfm");
    EXPECT_NEAR(back[i].lat, cams[i].lat, 1e-9);
    EXPECT_NEAR(back[i].lon, cams[i].lon, 1e-9);
    EXPECT_NEAR(back[i].alt_m, cams[i].alt_m, 1e-3);
    EXPECT_NEAR(back[i].yaw_deg, cams[i].yaw_deg, 1e-3);
    EXPECT_NEAR(back[i].sigma_m, cams[i].sigma_m, 1e-3);
  }
  const std::string old = (f.s.dir / "outputs/cameras_old.csv").string();
  WriteFileAtomic(old, "image,lat,lon,alt_m,yaw_deg\r\na.jpg,50.1,-1.2,30.5,90\r\n");
  const std::vector<GeolocatedCamera> old_rows = ReadCamerasCsv(old);
  ASSERT_EQ(old_rows.size(), 1u);
  EXPECT_EQ(old_rows[0].image, "a.jpg");
  EXPECT_EQ(old_rows[0].source, "sfm");
  EXPECT_EQ(old_rows[0].sigma_m, 0.0);
  EXPECT_DOUBLE_EQ(old_rows[0].alt_m, 30.5);
  const std::string bad = (f.s.dir / "outputs/cameras_bad.csv").string();
  WriteFileAtomic(bad, "image,lat,lon,alt_m,yaw_deg,sigma_m,source\na.jpg,50.1,east,30,90,1,sfm\n");
  try {
    ReadCamerasCsv(bad);
    ADD_FAILURE() << "a malformed row was read";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kBadInput);
    EXPECT_NE(std::string(e.what()).find("cameras_bad.csv"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("row 2"), std::string::npos) << e.what();
  }
}

TEST(GeoJson, CamerasAndFootprintAreRfc7946LonLat) {
  const Fixture f = Make("geojson");
  const std::string cams_path = (f.s.dir / "outputs/cameras.geojson").string();
  WriteCamerasGeoJson(cams_path, GeolocateCameras(f.s.images_in_model, f.g));
  const Json cams = ReadJsonFile(cams_path);
  EXPECT_EQ(cams["type"], "FeatureCollection");
  ASSERT_EQ(cams["features"].size(), 9u);
  const Json& c0 = cams["features"][0];
  EXPECT_EQ(c0["type"], "Feature");
  EXPECT_EQ(c0["geometry"]["type"], "Point");
  EXPECT_NEAR(c0["geometry"]["coordinates"][0].get<double>(), f.s.lon0, 0.01);  // lon first
  EXPECT_NEAR(c0["geometry"]["coordinates"][1].get<double>(), f.s.lat0, 0.01);
  EXPECT_GT(c0["geometry"]["coordinates"][2].get<double>(), f.s.h0);
  EXPECT_FALSE(cams.contains("crs"));  // RFC 7946 drops the crs member

  const std::vector<LatLon> ring = RenderFootprint(f.s.nadir, f.g);
  const std::string fp_path = (f.s.dir / "outputs/footprint.geojson").string();
  WriteFootprintGeoJson(fp_path, ring, {{"source", "nadir"}});
  const Json fp = ReadJsonFile(fp_path);
  const Json& poly = fp["features"][0]["geometry"];
  EXPECT_EQ(poly["type"], "Polygon");
  const Json& r = poly["coordinates"][0];
  ASSERT_EQ(r.size(), 5u);
  EXPECT_EQ(r[0], r[4]);  // closed
  double area2 = 0;       // shoelace in (lon, lat): counter-clockwise exterior ring
  for (int i = 0; i < 4; ++i) {
    EXPECT_NEAR(r[i][0].get<double>(), f.s.lon0, 0.01);
    EXPECT_NEAR(r[i][1].get<double>(), f.s.lat0, 0.01);
    area2 += r[i][0].get<double>() * r[i + 1][1].get<double>() -
             r[i + 1][0].get<double>() * r[i][1].get<double>();
  }
  EXPECT_GT(area2, 0);
  // The corners are where the truth puts the render's corners (within 5 cm).
  const NadirView& v = f.s.nadir;
  const Eigen::Vector2d first_corner = v.ModelFromPixel(Eigen::Vector2d(-0.5, -0.5));
  const Eigen::Vector3d t = f.s.TrueWgs84FromLeveled({first_corner.x(), first_corner.y(), 0});
  double best = 1e9;
  for (const LatLon& ll : ring) {
    const Eigen::Vector3d e = f.s.TrueEnu().EnuFromWgs84(ll.lat, ll.lon, t.z());
    const Eigen::Vector3d te = f.s.TrueEnu().EnuFromWgs84(t.x(), t.y(), t.z());
    best = std::min(best, (e - te).head<2>().norm());
  }
  EXPECT_LT(best, 0.05);
}

// The error bars: a camera h metres above the ground gets the levelling's
// tilt times h on top of the registration's own sigma (REG.json's per-axis
// centre sigma, as a radial RMS), and one r metres from the registration's
// centre r times its scale and rotation sigmas, which are never under the
// floor at the footprint's RMS radius; georef.json carries the budget.
TEST(GeolocateCameras, SigmaIsTheRegistrationPlusHeightTimesTilt) {
  const fs::path dir = fs::path(GEOALIGN_TEST_TMP_DIR) / "export_sigma";
  fs::remove_all(dir);
  const SyntheticGeoref s = MakeSyntheticGeoref(dir);
  GeorefOptions options;
  options.ground_height_m = s.h0;
  const auto raster = GeoRaster::Open(s.satellite_tif);
  GeorefInputs in = InputsOf(s);
  in.registration.center_sigma_px = 0.5;  // per axis
  in.registration.scale_sigma_rel = 0.0;
  in.registration.rotation_sigma_deg = 0.0;
  in.tilt_sigma_deg = 1.0;
  in.tilt_source = "flight_plane";
  const GeorefResult g = ComputeGeoref(in, *raster, options);
  // The covariance's radial sigma and the floor no inlier count averages away.
  const double reg_m =
      std::hypot(0.5 * std::sqrt(2.0), options.registration_floor_px) * g.satellite_ground_gsd_m;
  EXPECT_NEAR(g.uncertainty.registration_sigma_m, reg_m, 1e-9);
  EXPECT_NEAR(g.uncertainty.registration_floor_m,
              options.registration_floor_px * g.satellite_ground_gsd_m, 1e-12);
  EXPECT_EQ(g.uncertainty.tilt_source, "flight_plane");
  // REG.json claims an exact scale and rotation: the floor, 0.3 px over the
  // footprint's RMS radius (its diagonal over sqrt 12, satellite pixels).
  const double footprint_rms_px =
      in.registration.scale * std::hypot(s.nadir.width, s.nadir.height) / std::sqrt(12.0);
  const double floor_rel = options.registration_floor_px / footprint_rms_px;
  EXPECT_NEAR(g.uncertainty.scale_sigma_rel, floor_rel, 1e-12);
  EXPECT_NEAR(g.uncertainty.rotation_sigma_deg, DegFromRad(floor_rel), 1e-12);
  const Eigen::Vector3d centre_enu =
      s.enu_from_leveled *
      Eigen::Vector3d(g.uncertainty.center_leveled.x(), g.uncertainty.center_leveled.y(), 0.0);
  auto similarity_m = [&](size_t i) {
    return (s.camera_centers_enu[i] - centre_enu).head<2>().norm() * std::sqrt(2.0) * floor_rel;
  };
  const std::vector<GeolocatedCamera> cams = GeolocateCameras(s.images_in_model, g);
  ASSERT_EQ(cams.size(), s.camera_centers_enu.size());
  for (size_t i = 0; i < cams.size(); ++i) {
    const double h = s.camera_centers_enu[i].z();  // above the ground at ENU z = 0
    const double tilt_m = h * std::tan(RadFromDeg(1.0));
    EXPECT_NEAR(cams[i].sigma_m, std::hypot(reg_m, tilt_m, similarity_m(i)), 0.02 * tilt_m)
        << cams[i].image;
  }
  // Without the levelling's sigma (an old level.json): the registration only,
  // and a warning.
  GeorefInputs old = InputsOf(s);
  old.registration.center_sigma_px = 0.5;
  old.registration.scale_sigma_rel = old.registration.rotation_sigma_deg = 0.0;
  const GeorefResult g_old = ComputeGeoref(old, *raster, options);
  EXPECT_FALSE(g_old.uncertainty.tilt_known);
  bool warned = false;
  for (const auto& w : g_old.warnings) warned = warned || w.find("error bars") != std::string::npos;
  EXPECT_TRUE(warned);
  const std::vector<GeolocatedCamera> cams_old = GeolocateCameras(s.images_in_model, g_old);
  for (size_t i = 0; i < cams_old.size(); ++i) {
    EXPECT_NEAR(cams_old[i].sigma_m, std::hypot(reg_m, similarity_m(i)), 1e-3 * reg_m)
        << cams_old[i].image;
  }
  // The budget survives georef.json.
  const std::string path = (dir / "georef.json").string();
  WriteGeorefJson(path, g);
  const GeorefResult back = ReadGeorefJson(path);
  EXPECT_TRUE(back.uncertainty.tilt_known);
  EXPECT_NEAR(back.uncertainty.tilt_sigma_deg, 1.0, 1e-12);
  EXPECT_NEAR(back.uncertainty.registration_sigma_m, reg_m, 1e-12);
  EXPECT_NEAR(back.uncertainty.registration_floor_m, g.uncertainty.registration_floor_m, 1e-12);
  EXPECT_LT((back.uncertainty.center_leveled - g.uncertainty.center_leveled).norm(), 1e-12);
  const std::vector<GeolocatedCamera> again = GeolocateCameras(s.images_in_model, back);
  for (size_t i = 0; i < cams.size(); ++i) EXPECT_NEAR(again[i].sigma_m, cams[i].sigma_m, 1e-9);
}

// The cameras' spread over the ground (reconstruct/distortion.h): a model
// whose cameras spread 2% wider than its ground about their centre, the GPS
// fit's scale (which follows the cameras) 2% under the registration's with a
// 0.2% sigma, the lens profile's prior 1%: the weighed error (2% x 25/26) is
// taken out, the cameras land within a few centimetres of the truth instead
// of 2% of their distance from the centre, and their sigma carries what is
// left (0.196%) times that distance. Without GPS only the sigma grows.
TEST(GeolocateCameras, TheGpsTakesTheCamerasSpreadErrorOut) {
  const fs::path dir = fs::path(GEOALIGN_TEST_TMP_DIR) / "export_spread";
  fs::remove_all(dir);
  SyntheticGeoref s = MakeSyntheticGeoref(dir);
  GeorefOptions options;
  options.ground_height_m = s.h0;
  options.registration_floor_px = 0;  // the registration's scale exact, as REG.json says
  const auto raster = GeoRaster::Open(s.satellite_tif);
  const double spread = 0.02;
  Eigen::Vector2d pivot = Eigen::Vector2d::Zero();
  for (const PosedImage& im : s.images_in_model) {
    pivot += (s.leveled_from_model * CameraCenter(im)).head<2>();
  }
  pivot /= static_cast<double>(s.images_in_model.size());
  const Sim3 model_from_leveled = s.leveled_from_model.Inverse();
  double max_reach_m = 0;
  for (PosedImage& im : s.images_in_model) {
    Eigen::Vector3d l = s.leveled_from_model * CameraCenter(im);
    max_reach_m = std::max(max_reach_m, (l.head<2>() - pivot).norm() * s.enu_from_leveled.scale);
    l.head<2>() = pivot + (1.0 + spread) * (l.head<2>() - pivot);
    im.cam_from_world.translation = -(im.cam_from_world.rotation * (model_from_leveled * l));
  }
  ASSERT_GT(max_reach_m, 5.0);
  GeorefInputs in = InputsOf(s);
  in.registration.center_sigma_px = 0.1;
  in.registration.scale_sigma_rel = in.registration.rotation_sigma_deg = 0.0;
  in.tilt_sigma_deg = 0.0;
  in.camera_spread_sigma_rel = 0.01;
  GpsPrior gps;
  gps.enu_from_leveled = s.enu_from_leveled;
  gps.enu_from_leveled.scale /= 1.0 + spread;
  gps.origin_lat = s.lat0;
  gps.origin_lon = s.lon0;
  gps.origin_h = s.h0;
  gps.camera_mean_leveled = Eigen::Vector3d(pivot.x(), pivot.y(), 0.0);
  gps.scale_sigma_rel = 0.002;
  in.gps_prior = gps;
  const GeorefResult g = ComputeGeoref(in, *raster, options);
  const GeorefUncertainty& u = g.uncertainty;
  ASSERT_TRUE(u.camera_spread_gps_rel.has_value());
  EXPECT_NEAR(*u.camera_spread_gps_rel, spread, 1e-3);
  EXPECT_NEAR(u.camera_spread_correction_rel, *u.camera_spread_gps_rel * 25.0 / 26.0, 1e-9);
  EXPECT_NEAR(u.camera_spread_sigma_rel, 1.0 / std::sqrt(1e4 + 2.5e5), 1e-9);
  const std::vector<GeolocatedCamera> cams = GeolocateCameras(s.images_in_model, g);
  ASSERT_EQ(cams.size(), s.camera_centers_enu.size());
  // Horizontal error against the truth, in the truth's ENU.
  auto error_m = [&](const GeolocatedCamera& c, size_t i) {
    const Eigen::Vector3d got = s.TrueEnu().EnuFromWgs84(c.lat, c.lon, c.alt_m);
    return (got - s.camera_centers_enu[i]).head<2>().norm();
  };
  double worst = 0;
  for (size_t i = 0; i < cams.size(); ++i) worst = std::max(worst, error_m(cams[i], i));
  // Left: 2% / 26 of the reach, and the registration's own error.
  EXPECT_LT(worst, 0.001 * max_reach_m + 0.05) << "reach " << max_reach_m;
  // The same model without GPS: the cameras stay where the model has them,
  // and their sigma gains the lens profile's 1% of their distance from the
  // render's centre.
  in.gps_prior.reset();
  const GeorefResult no_gps = ComputeGeoref(in, *raster, options);
  EXPECT_DOUBLE_EQ(no_gps.uncertainty.camera_spread_correction_rel, 0.0);
  in.camera_spread_sigma_rel.reset();
  const GeorefResult unprofiled = ComputeGeoref(in, *raster, options);
  const std::vector<GeolocatedCamera> raw = GeolocateCameras(s.images_in_model, no_gps);
  const std::vector<GeolocatedCamera> base = GeolocateCameras(s.images_in_model, unprofiled);
  for (size_t i = 0; i < raw.size(); ++i) {
    EXPECT_LT((raw[i].enu - base[i].enu).norm(), 1e-9);
    const Eigen::Vector3d l = s.leveled_from_model * CameraCenter(s.images_in_model[i]);
    const double reach_m =
        (l.head<2>() - no_gps.uncertainty.center_leveled).norm() * no_gps.scale_m_per_unit;
    EXPECT_NEAR(raw[i].sigma_m, std::hypot(base[i].sigma_m, 0.01 * reach_m), 1e-9);
  }
  // The correction survives georef.json.
  const std::string path = (dir / "georef.json").string();
  WriteGeorefJson(path, g);
  const GeorefResult back = ReadGeorefJson(path);
  EXPECT_NEAR(back.uncertainty.camera_spread_correction_rel, u.camera_spread_correction_rel, 1e-12);
  EXPECT_LT((back.uncertainty.camera_spread_center_leveled - u.camera_spread_center_leveled).norm(),
            1e-12);
  const std::vector<GeolocatedCamera> again = GeolocateCameras(s.images_in_model, back);
  for (size_t i = 0; i < cams.size(); ++i) {
    EXPECT_LT((again[i].enu - cams[i].enu).norm(), 1e-6);
    EXPECT_NEAR(again[i].sigma_m, cams[i].sigma_m, 1e-9);
  }
}

TEST(WriteOrthoTif, GdalReadableWithCrsCornersAndAlpha) {
  const Fixture f = Make("ortho");
  const NadirView& v = f.s.nadir;
  ImageU8 rgba(v.width, v.height, 4, 0);
  for (int y = 0; y < v.height; ++y) {
    for (int x = 0; x < v.width; ++x) {
      uint8_t* p = rgba.Pixel(x, y);
      p[0] = static_cast<uint8_t>(x);
      p[1] = static_cast<uint8_t>(y);
      p[2] = 50;
      p[3] = (x < 10) ? 0 : 255;
    }
  }
  const std::string path = (f.s.dir / "outputs/ortho.tif").string();
  WriteOrthoTif(path, rgba, v, f.g);
  const auto raster = GeoRaster::Open(path);
  EXPECT_EQ(raster->Epsg(), 32613);
  EXPECT_EQ(raster->Width(), v.width);
  EXPECT_EQ(raster->BandCount(), 4);
  // Every corner (and the centre) lands where the truth says, in UTM 13N.
  for (const Eigen::Vector2d& px :
       {Eigen::Vector2d(-0.5, -0.5), Eigen::Vector2d(v.width - 0.5, -0.5),
        Eigen::Vector2d(v.width - 0.5, v.height - 0.5), Eigen::Vector2d(159.5, 119.5)}) {
    const Eigen::Vector2d xy = v.ModelFromPixel(px);
    const Eigen::Vector3d t = f.s.TrueWgs84FromLeveled({xy.x(), xy.y(), 0});
    const Eigen::Vector2d utm = UtmFromWgs84(t.x(), t.y(), {13, true});
    EXPECT_LT((raster->CrsFromPixel(px) - utm).norm(), 0.05) << px.transpose();
  }
  const RasterWindow w = raster->Read(0, 0, v.width, v.height, v.width, v.height);
  EXPECT_EQ(*w.mask.Pixel(5, 5), 0);
  EXPECT_EQ(*w.mask.Pixel(50, 5), 255);
  EXPECT_EQ(w.image.Pixel(50, 7)[0], 50);
  EXPECT_EQ(w.image.Pixel(50, 7)[1], 7);

  // gdalinfo itself, when installed, reports the CRS and the same corner.
  std::unique_ptr<FILE, int (*)(FILE*)> pipe(
      popen(("gdalinfo -json '" + path + "' 2>/dev/null").c_str(), "r"), pclose);
  std::string text;
  char buf[4096];
  while (pipe && fgets(buf, sizeof(buf), pipe.get())) text += buf;
  if (text.empty()) GTEST_SKIP() << "gdalinfo not installed; GDAL-readability checked above";
  const Json info = Json::parse(text);
  EXPECT_NE(info["coordinateSystem"]["wkt"].get<std::string>().find("UTM zone 13N"),
            std::string::npos);
  const Eigen::Vector2d ul = raster->CrsFromPixel({-0.5, -0.5});
  EXPECT_NEAR(info["cornerCoordinates"]["upperLeft"][0].get<double>(), ul.x(), 1e-3);
  EXPECT_NEAR(info["cornerCoordinates"]["upperLeft"][1].get<double>(), ul.y(), 1e-3);
  EXPECT_EQ(info["bands"][3]["colorInterpretation"], "Alpha");
}

TEST(WriteOrthoTif, NorthUpOptionResamplesOntoANorthUpGrid) {
  const Fixture f = Make("ortho_north_up");
  const NadirView& v = f.s.nadir;
  ImageU8 rgba(v.width, v.height, 4, 0);
  for (int y = 0; y < v.height; ++y) {
    for (int x = 0; x < v.width; ++x) {
      uint8_t* p = rgba.Pixel(x, y);
      p[0] = static_cast<uint8_t>(x < v.width / 2 ? 40 : 200);
      p[1] = 100;
      p[2] = 100;
      p[3] = 255;
    }
  }
  GeoTiffWriteOptions options;
  options.north_up = true;
  const std::string path = (f.s.dir / "ortho_north_up.tif").string();
  WriteOrthoTif(path, rgba, v, f.g, options);
  const auto raster = GeoRaster::Open(path);
  EXPECT_EQ(raster->Epsg(), 32613);
  EXPECT_EQ(raster->geo_transform()[2], 0.0);
  EXPECT_EQ(raster->geo_transform()[4], 0.0);
  EXPECT_EQ(raster->BandCount(), 4);
  const RasterWindow w =
      raster->Read(0, 0, raster->Width(), raster->Height(), raster->Width(), raster->Height());
  EXPECT_EQ(*w.mask.Pixel(0, 0), 0);  // a corner outside the rotated render
  // A point well inside the left half of the render, and one in the right half.
  const GeoTransform gt = OrthoGeoTransform(v, f.g);
  for (const auto& [col, red] :
       {std::pair<double, int>{60.5, 40}, std::pair<double, int>{260.5, 200}}) {
    const Eigen::Vector2d crs(gt[0] + col * gt[1] + 120 * gt[2], gt[3] + col * gt[4] + 120 * gt[5]);
    const Eigen::Vector2d px = raster->PixelFromCrs(crs);
    const int x = static_cast<int>(std::lround(px.x())), y = static_cast<int>(std::lround(px.y()));
    EXPECT_EQ(*w.mask.Pixel(x, y), 255);
    EXPECT_EQ(w.image.Pixel(x, y)[0], red);
  }
}

TEST(WriteModelGeoPly, OffsetInHeaderAndPointsInUtm) {
  const Fixture f = Make("ply");
  PointCloud cloud;
  for (const Eigen::Vector3d& c : f.s.camera_centers_enu) {
    cloud.positions.push_back((f.s.enu_from_leveled * f.s.leveled_from_model).Inverse() *
                              Eigen::Vector3d(c.x(), c.y(), 0));
    cloud.colors.push_back({10, 20, 30});
  }
  const std::string path = (f.s.dir / "outputs/model_geo.ply").string();
  WriteModelGeoPly(path, cloud, f.g);
  const std::string text = ReadFileToString(path);
  char expected[128];
  std::snprintf(expected, sizeof(expected), "comment offset %.17g %.17g %.17g", f.g.crs_offset.x(),
                f.g.crs_offset.y(), f.g.crs_offset.z());
  EXPECT_NE(text.find(expected), std::string::npos);
  const PointCloud back = ReadPointsPly(path);
  EXPECT_EQ(back.origin, f.g.crs_offset);
  ASSERT_EQ(back.size(), cloud.size());
  for (size_t i = 0; i < back.size(); ++i) {
    const Eigen::Vector3d& c = f.s.camera_centers_enu[i];
    const Eigen::Vector3d t = f.s.TrueEnu().Wgs84FromEnu({c.x(), c.y(), 0});
    const Eigen::Vector2d utm = UtmFromWgs84(t.x(), t.y(), {13, true});
    const Eigen::Vector3d world = back.origin + back.positions[i];
    EXPECT_LT((world.head<2>() - utm).norm(), 0.05);
    EXPECT_NEAR(world.z(), t.z(), 0.05);
    EXPECT_LT(back.positions[i].head<2>().norm(), 1000.0);  // small numbers in the file
  }
}

}  // namespace
}  // namespace geoalign
