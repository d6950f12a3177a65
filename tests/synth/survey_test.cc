// `geoalign synth`: the survey's files agree with its truth (EXIF, GeoTIFF
// CRS and corners, poses), and COLMAP reconstructs the `test` preset.
#include "synth/survey.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>

#include <gtest/gtest.h>

#include "core/gimbal.h"
#include "core/json_io.h"
#include "core/transforms.h"
#include "georef/geodesy.h"
#include "georef/raster.h"
#include "reconstruct/exif.h"
#include "tests/shell_run.h"

namespace geoalign {
namespace {
namespace fs = std::filesystem;

using Result = testing::ShellResult;
using testing::RunShell;

SynthSurveyOptions TinySurvey(const std::string& name) {
  SynthSurveyOptions o;
  o.out_dir = (fs::path(GEOALIGN_TEST_TMP_DIR) / name).string();
  fs::remove_all(o.out_dir);
  o.seed = 3;
  o.camera.width = 200;
  o.camera.height = 150;
  o.camera.focal_px = 180;
  o.flight.num_images = 4;
  o.flight.altitude_m = 60;
  o.photo_samples_per_axis = 1;
  o.satellite_gsd_m = 1.0;
  return o;
}

TEST(Synth, FilesAgreeWithTruth) {
  SynthSurveyOptions o = TinySurvey("tiny_noisy");
  o.gps = "noisy";
  o.gps_noise_m = 2.0;
  const SynthSurveyReport r = GenerateSynthSurvey(o);
  ASSERT_EQ(r.num_images, 4);
  const Json truth = ReadJsonFile(r.truth_path);
  const int epsg = truth["crs"]["epsg"].get<int>();
  EXPECT_EQ(epsg, 32613);  // 107.9 W is UTM zone 13 north
  const UtmZone zone{13, true};
  const Eigen::Vector2d origin_en(truth["origin"]["easting"].get<double>(),
                                  truth["origin"]["northing"].get<double>());
  const Eigen::Vector2d expected_en = UtmFromWgs84(o.lat_deg, o.lon_deg, zone);
  EXPECT_NEAR((origin_en - expected_en).norm(), 0.0, 1e-6);

  // The satellite GeoTIFF: CRS and corners as truth.json says, centred on the flight.
  auto raster = GeoRaster::Open(r.satellite_path);
  EXPECT_EQ(raster->Epsg(), epsg);
  const auto& gt = raster->geo_transform();
  const Json& tgt = truth["satellite"]["geo_transform"];
  for (int k = 0; k < 6; ++k) EXPECT_NEAR(gt[k], tgt[k].get<double>(), 1e-6) << k;
  EXPECT_EQ(raster->Width(), truth["satellite"]["width"].get<int>());
  EXPECT_NEAR(gt[1], 1.0, 1e-12);
  const Eigen::Vector2d centre = raster->CrsFromPixel(
      Eigen::Vector2d(raster->Width() / 2.0 - 0.5, raster->Height() / 2.0 - 0.5));
  EXPECT_NEAR((centre - origin_en).norm(), 0.0, 1e-6);
  // Several times wider than the flight's footprint.
  EXPECT_GE(raster->Width() * gt[1], 2.9 * 2 * truth["flight"]["half_extent_m"].get<double>());
  const LatLon ll = raster->Wgs84FromCrs(origin_en);
  EXPECT_NEAR(ll.lat, o.lat_deg, 1e-9);
  EXPECT_NEAR(ll.lon, o.lon_deg, 1e-9);

  const Json& cam = truth["camera"];
  EXPECT_EQ(cam["model"].get<std::string>(), "SIMPLE_PINHOLE");
  ASSERT_EQ(truth["images"].size(), 4u);
  for (const Json& im : truth["images"]) {
    // Pose: the centre is -R^T t, the CRS centre is origin + world, lat/lon agree with UTM.
    const Eigen::MatrixXd m = MatrixFromJson(im["cam_from_world"], 3, 4, "cam_from_world");
    const Eigen::Vector3d c = -m.block<3, 3>(0, 0).transpose() * m.col(3);
    const Json& cw = im["center_world"];
    EXPECT_NEAR((c - Eigen::Vector3d(cw[0], cw[1], cw[2])).norm(), 0.0, 1e-9);
    const Json& cc = im["center_crs"];
    EXPECT_NEAR(cc[0].get<double>(), origin_en.x() + c.x(), 1e-6);
    EXPECT_NEAR(cc[2].get<double>(), o.origin_height_m + c.z(), 1e-9);
    const Eigen::Vector2d ll_img = Wgs84FromUtm(Eigen::Vector2d(cc[0], cc[1]), zone);
    EXPECT_NEAR(ll_img.x(), im["lat"].get<double>(), 1e-9);
    // EXIF: focal and GPS, noisy but within 5 sigma of the truth.
    const fs::path path = fs::path(o.out_dir) / "images" / im["name"].get<std::string>();
    std::string error;
    const auto meta = ReadImageMetadata(path, &error);
    ASSERT_TRUE(meta) << error;
    EXPECT_EQ(meta->width, 200);
    ASSERT_TRUE(meta->gps.has_value());
    const Eigen::Vector2d en_gps =
        UtmFromWgs84(meta->gps->latitude_deg, meta->gps->longitude_deg, zone);
    EXPECT_LT((en_gps - Eigen::Vector2d(cc[0], cc[1])).norm(), 5 * 2.0 * std::sqrt(2.0));
    EXPECT_GT((en_gps - Eigen::Vector2d(cc[0], cc[1])).norm(), 1e-3);  // noise was added
    ASSERT_TRUE(meta->FocalLengthPixels().has_value());
    EXPECT_NEAR(*meta->FocalLengthPixels(), 180.0, 180.0 * 0.03);  // integer 35 mm equivalent
    // The image top faces the heading (0 grid degrees) turned by the grid convergence.
    EXPECT_LT(std::abs(std::remainder(
                  im["yaw_deg"].get<double>() - im["grid_yaw_deg"].get<double>(), 360.0)),
              2.0);
  }
}

// The XMP of `--xmp dji` reads like a DJI photo's: near nadir the roll is
// the small sideways tilt and the yaw the heading of the image top (never the
// gimbal-lock split, yaw ~heading + 90 and roll ~-90), and core/gimbal.h turns
// the angles back into the true attitude (to the 2 decimals written).
TEST(Synth, DjiXmpIsTheAttitudeAsADjiGimbalReportsIt) {
  for (const double tilt_deg : {0.0, 30.0}) {
    SynthSurveyOptions o = TinySurvey("tiny_dji_" + std::to_string(static_cast<int>(tilt_deg)));
    o.xmp = "dji";
    o.gimbal_noise_deg = 0.0, o.gimbal_bias_deg = 0.0;  // the angles of the true attitude
    o.flight.tilt_deg = tilt_deg;
    o.flight.heading_deg = 358.0;
    const SynthSurveyReport r = GenerateSynthSurvey(o);
    const Json truth = ReadJsonFile(r.truth_path);
    ASSERT_EQ(truth["images"].size(), 4u);
    for (const Json& im : truth["images"]) {
      std::string error;
      const auto meta =
          ReadImageMetadata(fs::path(o.out_dir) / "images" / im["name"].get<std::string>(), &error);
      ASSERT_TRUE(meta) << error;
      ASSERT_TRUE(meta->gimbal_pitch_deg && meta->gimbal_roll_deg && meta->gimbal_yaw_deg);
      const GimbalAngles a{*meta->gimbal_yaw_deg, *meta->gimbal_pitch_deg, *meta->gimbal_roll_deg};
      // 1 degree of attitude noise per axis (the flight's), 4 sigma.
      EXPECT_LT(std::abs(a.roll_deg), 4.0) << im["name"];
      EXPECT_NEAR(a.pitch_deg, tilt_deg - 90.0, 4.0) << im["name"];
      EXPECT_LT(std::abs(std::remainder(a.yaw_deg - im["yaw_deg"].get<double>(), 360.0)), 4.0)
          << im["name"] << " yaw " << a.yaw_deg << " image top " << im["yaw_deg"];
      EXPECT_EQ(meta->flight_yaw_deg, meta->gimbal_yaw_deg);
      // The attitude back, in the world (grid) frame: true bearing = grid + convergence.
      const Eigen::Matrix3d cam_from_world =
          MatrixFromJson(im["cam_from_world"], 3, 4, "cam_from_world").block<3, 3>(0, 0);
      const double convergence =
          std::remainder(im["yaw_deg"].get<double>() - im["grid_yaw_deg"].get<double>(), 360.0);
      const Eigen::Matrix3d world_from_enu =
          Eigen::AngleAxisd(RadFromDeg(convergence), Eigen::Vector3d::UnitZ()).toRotationMatrix();
      const Eigen::Matrix3d read = world_from_enu * EnuFromCamera(a);
      const double angle_deg = DegFromRad(Eigen::AngleAxisd(read * cam_from_world).angle());
      EXPECT_LT(angle_deg, 0.02) << im["name"];
      // truth.json records what was written.
      EXPECT_NEAR(im["exif_dji"]["gimbal_roll_deg"].get<double>(), a.roll_deg, 0.006);
    }
  }
}

TEST(Synth, GpsNoneWritesNoGps) {
  SynthSurveyOptions o = TinySurvey("tiny_nogps");
  o.gps = "none";
  o.flight.num_images = 2;
  const SynthSurveyReport r = GenerateSynthSurvey(o);
  for (const std::string& path : r.image_paths) {
    std::string error;
    const auto meta = ReadImageMetadata(path, &error);
    ASSERT_TRUE(meta) << error;
    EXPECT_FALSE(meta->gps.has_value()) << path;
    EXPECT_TRUE(meta->focal_length_mm.has_value());
  }
  EXPECT_TRUE(ReadJsonFile(r.truth_path)["images"][0]["exif_gps"].is_null());
}

TEST(Synth, BadOptionsAreUsageErrors) {
  const Result r = RunShell(std::string(GEOALIGN_BINARY) + " synth --out /tmp/x --flight zigzag");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("zigzag"), std::string::npos) << r.out;
  const Result g = RunShell(std::string(GEOALIGN_BINARY) + " synth --out /tmp/x --gps sometimes");
  EXPECT_EQ(g.code, 2) << g.out;
  const Result t =
      RunShell(std::string(GEOALIGN_BINARY) + " synth --out /tmp/x --texture /no/such.tif");
  EXPECT_EQ(t.code, 3) << t.out;
}

// COLMAP (CPU) reconstructs the `test` preset with >= 90% of the photos.
TEST(Synth, ColmapReconstructsTestPreset) {
  if (RunShell("colmap help").code != 0)
    GTEST_SKIP() << "colmap is not installed; skipping the COLMAP integration test";
  const fs::path dir = fs::path(GEOALIGN_TEST_TMP_DIR) / "colmap_test_preset";
  fs::remove_all(dir);
  const auto t0 = std::chrono::steady_clock::now();
  const Result s = RunShell(std::string(GEOALIGN_BINARY) + " synth --preset test --quiet --out '" +
                            (dir / "survey").string() + "'");
  ASSERT_EQ(s.code, 0) << s.out;
  const auto t1 = std::chrono::steady_clock::now();
  const std::string db = (dir / "db.db").string(), images = (dir / "survey" / "images").string();
  fs::create_directories(dir / "sparse");
  const std::string env = "QT_QPA_PLATFORM=offscreen ";
  Result c = RunShell(env + "colmap feature_extractor --database_path '" + db + "' --image_path '" +
                      images +
                      "' --ImageReader.single_camera 1 --ImageReader.camera_model SIMPLE_RADIAL"
                      " --SiftExtraction.use_gpu 0 --SiftExtraction.num_threads 2 "
                      "--SiftExtraction.max_num_features 2000");
  ASSERT_EQ(c.code, 0) << c.out;
  c = RunShell(env + "colmap exhaustive_matcher --database_path '" + db +
               "' --SiftMatching.use_gpu 0 --SiftMatching.num_threads 2");
  ASSERT_EQ(c.code, 0) << c.out;
  c = RunShell(env + "colmap mapper --database_path '" + db + "' --image_path '" + images +
               "' --output_path '" + (dir / "sparse").string() + "' --Mapper.num_threads 2");
  ASSERT_EQ(c.code, 0) << c.out;
  int best = 0;
  for (const auto& entry : fs::directory_iterator(dir / "sparse")) {
    const Result a = RunShell("colmap model_analyzer --path '" + entry.path().string() + "'");
    const size_t pos = a.out.find("Registered images:");
    if (pos != std::string::npos) best = std::max(best, std::atoi(a.out.c_str() + pos + 18));
  }
  const int total = ReadJsonFile(dir / "survey" / "truth.json")["images"].size();
  const auto t2 = std::chrono::steady_clock::now();
  std::printf("synth test preset: %d photos in %.1f s; COLMAP registered %d/%d in %.1f s\n", total,
              std::chrono::duration<double>(t1 - t0).count(), best, total,
              std::chrono::duration<double>(t2 - t1).count());
  EXPECT_GE(best, static_cast<int>(std::ceil(0.9 * total)));
}

}  // namespace
}  // namespace geoalign
