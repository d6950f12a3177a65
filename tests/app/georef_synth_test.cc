// Composition on a real `geoalign synth` survey with a perfect registration
// (issue 7): the model is the survey's true world frame put through an
// arbitrary similarity (an SfM frame of unknown scale, rotation and origin),
// level.json undoes it, nadir.json is a view over the levelled frame, and
// REG.json is the exact render-pixel -> satellite-pixel map computed from
// truth.json's satellite geotransform. georef must put every camera within
// 0.05 m of its true position (lat/lon/ellipsoidal height and UTM).
#include <cmath>
#include <filesystem>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "core/json_io.h"
#include "core/scene.h"
#include "core/transforms.h"
#include "georef/geodesy.h"
#include "georef/georef.h"
#include "georef/raster.h"
#include "pipeline/pipeline_stages.h"
#include "tests/cli_runner.h"

namespace geoalign {
namespace {

namespace fs = std::filesystem;

TEST(GeorefSynthSurvey, PerfectRegistrationPutsCamerasWithin5cmOfTruth) {
  const fs::path dir = fs::path(GEOALIGN_TEST_TMP_DIR) / "georef_synth";
  fs::remove_all(dir);
  fs::create_directories(dir);
  // A small survey: 6 photos are enough, the chain is what is under test.
  const CliResult synth =
      RunCli("synth --preset test --num-images 6 --out '" + (dir / "survey").string() + "'");
  ASSERT_EQ(synth.code, 0) << synth.out;
  const Json truth = ReadJsonFile(dir / "survey" / "truth.json");
  const double e0 = truth["origin"]["easting"].get<double>(),
               n0 = truth["origin"]["northing"].get<double>();
  const double h0 = truth["origin"]["height_m"].get<double>();
  const int zone = truth["crs"]["utm_zone"].get<int>();
  const Json& gt = truth["satellite"]["geo_transform"];
  ASSERT_EQ(gt[2].get<double>(), 0.0);
  ASSERT_EQ(gt[4].get<double>(), 0.0);

  // The levelled frame is the world frame (UTM grid metres minus the origin,
  // ellipsoidal height minus origin.height_m): ground near Z = 0, +Z up.
  // The "SfM" model frame is an arbitrary similarity of it.
  const Sim3 model_from_world(
      0.137,
      Eigen::Quaterniond(Eigen::AngleAxisd(2.1, Eigen::Vector3d(0.3, -0.5, 0.8).normalized())),
      Eigen::Vector3d(4.2, -1.7, 9.3));
  const Sim3 leveled_from_model = model_from_world.Inverse();
  Json level;
  level["leveled_from_model"] = JsonFromMatrix(leveled_from_model.ToMatrix4());
  WriteJsonFileAtomic(dir / "level.json", level);

  // A 640x480 render at 0.3 m per pixel over the flight (levelled units are metres here).
  const double gsd = 0.3;
  const int w = 640, h = 480;
  Eigen::Matrix<double, 2, 3> leveled_from_pixel;
  leveled_from_pixel << gsd, 0, -0.5 * w * gsd + 0.5 * gsd, 0, -gsd, 0.5 * h * gsd - 0.5 * gsd;
  Json nadir = {{"center", {0.0, 0.0}}, {"gsd", gsd},         {"width", w},
                {"height", h},          {"frame", "leveled"}, {"source", "truth"}};
  nadir["model_from_pixel"] = JsonFromMatrix(leveled_from_pixel);
  WriteJsonFileAtomic(dir / "nadir.json", nadir);

  // The perfect registration: render pixel -> leveled -> UTM -> satellite
  // pixel (pixel centres at (i + 0.5) steps from the geotransform's corner,
  // as GeoRaster counts them), all affine, so exactly a similarity.
  Eigen::Matrix<double, 2, 3> satellite_from_pixel;
  const double g0 = gt[0].get<double>(), g1 = gt[1].get<double>(), g3 = gt[3].get<double>(),
               g5 = gt[5].get<double>();
  satellite_from_pixel.row(0) = leveled_from_pixel.row(0) / g1;
  satellite_from_pixel(0, 2) = (leveled_from_pixel(0, 2) + e0 - g0) / g1 - 0.5;
  satellite_from_pixel.row(1) = leveled_from_pixel.row(1) / g5;
  satellite_from_pixel(1, 2) = (leveled_from_pixel(1, 2) + n0 - g3) / g5 - 0.5;
  Json reg = {{"status", "ok"},      {"reason", ""},       {"scale", gsd / g1},
              {"rotation_deg", 0.0}, {"num_matches", 500}, {"num_inliers", 400},
              {"inlier_ratio", 0.8}, {"confidence", 1.0},  {"residual_px", 0.0}};
  reg["satellite_from_query"] = JsonFromMatrix(satellite_from_pixel);
  WriteJsonFileAtomic(dir / "register.json", reg);

  const GeorefInputs in =
      ReadGeorefInputs((dir / "level.json").string(), (dir / "nadir.json").string(),
                       (dir / "register.json").string());
  const auto satellite = GeoRaster::Open((dir / "survey" / "satellite.tif").string());
  GeorefOptions options;
  options.ground_height_m = h0;  // levelled Z = 0 is origin.height_m
  const GeorefResult g = ComputeGeoref(in, *satellite, options);
  EXPECT_EQ(g.epsg, truth["crs"]["epsg"].get<int>());

  const LocalEnu enu(truth["origin"]["lat"].get<double>(), truth["origin"]["lon"].get<double>(),
                     h0);
  ASSERT_EQ(truth["images"].size(), 6u);
  for (const Json& t : truth["images"]) {
    SCOPED_TRACE(t["name"].get<std::string>());
    const Eigen::Vector3d c_world(t["center_world"][0].get<double>(),
                                  t["center_world"][1].get<double>(),
                                  t["center_world"][2].get<double>());
    const Eigen::Vector3d c_model = model_from_world * c_world;
    // lat / lon / ellipsoidal height, compared in metres (ENU at the origin).
    const Eigen::Vector3d llh = g.Wgs84FromModel(c_model);
    const Eigen::Vector3d got = enu.EnuFromWgs84(llh.x(), llh.y(), llh.z());
    const Eigen::Vector3d want = enu.EnuFromWgs84(t["lat"].get<double>(), t["lon"].get<double>(),
                                                  t["height_m"].get<double>());
    EXPECT_LT((got - want).head<2>().norm(), 0.05);
    EXPECT_NEAR(got.z(), want.z(), 0.05);
    // UTM through crs_from_model, against truth.json's center_crs.
    const Eigen::Vector3d crs = g.crs_from_model * c_model;
    EXPECT_NEAR(crs.x(), t["center_crs"][0].get<double>(), 0.05);
    EXPECT_NEAR(crs.y(), t["center_crs"][1].get<double>(), 0.05);
    EXPECT_NEAR(crs.z(), t["center_crs"][2].get<double>(), 0.05);
    // And the truth's own UTM agrees with GeographicLib's.
    const Eigen::Vector2d utm =
        UtmFromWgs84(t["lat"].get<double>(), t["lon"].get<double>(), {zone, true});
    EXPECT_NEAR(utm.x(), t["center_crs"][0].get<double>(), 1e-3);
  }
}

}  // namespace
}  // namespace geoalign
