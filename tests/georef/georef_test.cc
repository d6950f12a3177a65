#include "georef/georef.h"

#include <algorithm>
#include <cmath>
#include <filesystem>

#include <gtest/gtest.h>

#include "core/error.h"
#include "core/file_util.h"
#include "georef/apply.h"
#include "tests/expect_bad_input.h"
#include "tests/georef/synthetic_georef.h"

namespace geoalign {
namespace {

namespace fs = std::filesystem;
using testing_georef::MakeSyntheticGeoref;
using testing_georef::SyntheticGeoref;

fs::path TmpDir(const std::string& name) {
  const fs::path dir = fs::path(GEOALIGN_TEST_TMP_DIR) / ("georef_" + name);
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

GeorefResult Recover(const SyntheticGeoref& s, GeorefOptions options = {}) {
  const GeorefInputs in = InputsOf(s);
  const auto satellite = GeoRaster::Open(s.satellite_tif);
  return ComputeGeoref(in, *satellite, options);
}

TEST(ComputeGeoref, PerfectRegistrationPutsCamerasWithin5cmOfTruth) {
  const SyntheticGeoref s = MakeSyntheticGeoref(TmpDir("perfect"));
  GeorefOptions options;
  options.ground_height_m = s.h0;
  const GeorefResult g = Recover(s, options);
  EXPECT_EQ(g.epsg, 32613);
  EXPECT_EQ(g.vertical_reference, "ground_height");
  EXPECT_NEAR(g.scale_m_per_unit, 2.5, 1e-4);
  EXPECT_NEAR(g.ground_gsd_m, 0.5, 1e-4);
  // Leveled +Y is rotated 35 degrees counter-clockwise from north: bearing 325.
  EXPECT_NEAR(g.render_yaw_deg, 325.0, 1e-3);
  // EPSG:3857 is not conformal on the ellipsoid (east-west and north-south
  // scales differ by 0.4% at 39 N), so a similarity registration cannot be
  // exact over the 160 m x 120 m render; the recovered similarity still is.
  EXPECT_LT(g.enu_fit_residual_m, 0.2);
  EXPECT_LT(g.crs_fit_residual_m, 0.2);
  const LocalEnu truth = s.TrueEnu();
  for (size_t i = 0; i < s.images_in_model.size(); ++i) {
    SCOPED_TRACE(s.images_in_model[i].name);
    const Eigen::Vector3d c_model = CameraCenter(s.images_in_model[i]);
    // Latitude/longitude/height, exact path, compared in the true ENU frame.
    const Eigen::Vector3d llh = g.Wgs84FromModel(c_model);
    const Eigen::Vector3d got_enu = truth.EnuFromWgs84(llh.x(), llh.y(), llh.z());
    EXPECT_LT((got_enu - s.camera_centers_enu[i]).norm(), 0.05);
    // The output CRS through crs_from_model, against GeographicLib's UTM of the truth.
    const Eigen::Vector3d t = truth.Wgs84FromEnu(s.camera_centers_enu[i]);
    const Eigen::Vector2d utm = UtmFromWgs84(t.x(), t.y(), {13, true});
    const Eigen::Vector3d got_crs = g.crs_from_model * c_model;
    EXPECT_LT((got_crs.head<2>() - utm).norm(), 0.05);
    EXPECT_NEAR(got_crs.z(), t.z(), 0.05);  // heights scaled by k = 0.9996: 2 cm at 50 m
    const Eigen::Vector3d exact = ExactCrsFromModel(g, {c_model})[0];
    EXPECT_LT((exact.head<2>() - utm).norm(), 0.05);
    EXPECT_NEAR(exact.z(), t.z(), 0.05);
  }
}

TEST(ComputeGeoref, AnyEpsgAndNoVerticalReferenceWarns) {
  const SyntheticGeoref s = MakeSyntheticGeoref(TmpDir("epsg"));
  GeorefOptions options;
  options.output_epsg = 3857;  // Web Mercator metres are not ground metres
  const GeorefResult g = Recover(s, options);
  EXPECT_EQ(g.epsg, 3857);
  EXPECT_EQ(g.vertical_reference, "none");
  ASSERT_FALSE(g.warnings.empty());
  EXPECT_NE(g.warnings[0].find("no vertical reference"), std::string::npos);
  // crs scale = ground scale / cos(lat) (sphere; within the ellipsoid's 0.2%).
  EXPECT_NEAR(g.crs_from_model.scale / g.enu_from_model.scale, 1 / MercatorGroundScale(s.lat0),
              0.002 / MercatorGroundScale(s.lat0));
  EXPECT_TRUE(std::any_of(g.warnings.begin(), g.warnings.end(), [](const std::string& w) {
    return w.find("point scale") != std::string::npos;
  }));
  // Heights are relative to the ground: a camera 40-60 m up is 40-60 m "above the ellipsoid".
  const Eigen::Vector3d llh = g.Wgs84FromModel(CameraCenter(s.images_in_model[0]));
  EXPECT_NEAR(llh.z(), s.camera_centers_enu[0].z(), 0.05);
  GeorefOptions geographic;
  geographic.output_epsg = 4326;
  try {
    Recover(s, geographic);
    FAIL() << "EPSG:4326 accepted as an output CRS";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kUsage);
  }
}

TEST(ComputeGeoref, InvalidOptionsAreUsageErrors) {
  const SyntheticGeoref s = MakeSyntheticGeoref(TmpDir("bad_options"));
  GeorefOptions options;
  options.ground_height_m = 20000;  // out of range
  std::string error;
  EXPECT_FALSE(options.IsValid(&error));
  try {
    Recover(s, options);
    FAIL() << "invalid options accepted";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kUsage);
    EXPECT_NE(std::string(e.what()).find("ground_height_m"), std::string::npos) << e.what();
  }
}

TEST(GeorefJson, WritesTheEffectiveOptions) {
  const SyntheticGeoref s = MakeSyntheticGeoref(TmpDir("options"));
  GeorefOptions options;
  options.ground_height_m = s.h0;
  const std::string path = (s.dir / "georef.json").string();
  WriteGeorefJson(path, Recover(s, options), JsonFromGeorefOptions(options));
  const Json j = ReadJsonFile(path);
  EXPECT_EQ(j["options"]["ground_height_m"].get<double>(), s.h0);
  EXPECT_EQ(j["options"]["grid_samples"], 9);
}

TEST(ComputeGeoref, GpsPriorGivesTheVerticalReference) {
  const SyntheticGeoref s = MakeSyntheticGeoref(TmpDir("gps"));
  GeorefInputs in = InputsOf(s);
  GpsPrior prior;
  prior.enu_from_leveled = s.enu_from_leveled;  // GPS agrees with the truth here
  prior.origin_lat = s.lat0;
  prior.origin_lon = s.lon0;
  prior.origin_h = s.h0 + 1.5;  // 1.5 m height offset in the GPS
  in.gps_prior = prior;
  const GeorefResult g = ComputeGeoref(in, *GeoRaster::Open(s.satellite_tif));
  EXPECT_EQ(g.vertical_reference, "gps");
  EXPECT_NEAR(g.ground_height_m, s.h0 + 1.5, 0.01);
}

TEST(ComputeGeoref, RejectedRegistrationIsNoAnswer) {
  const SyntheticGeoref s = MakeSyntheticGeoref(TmpDir("rejected"));
  GeorefInputs in = InputsOf(s);
  in.registration.status = "rejected";
  in.registration.reason = "confidence 0.1 under the gate";
  try {
    ComputeGeoref(in, *GeoRaster::Open(s.satellite_tif));
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kNoAnswer);
    EXPECT_NE(std::string(e.what()).find("confidence 0.1"), std::string::npos);
  }
}

TEST(ComputeGeoref, MirroredRegistrationIsRefused) {
  const SyntheticGeoref s = MakeSyntheticGeoref(TmpDir("mirror"));
  GeorefInputs in = InputsOf(s);
  in.registration.satellite_from_query.col(1) *= -1;  // flips the render vertically
  EXPECT_THROW(ComputeGeoref(in, *GeoRaster::Open(s.satellite_tif)), std::invalid_argument);
}

using testing::ExpectBadInput;

// level.json, nadir.json and the gps_prior block have their owners' readers
// (tests/reconstruct/workspace_test.cc, tests/core/nadir_view_test.cc).
TEST(ReadRegistrationJson, BadFilesAreBadInputNamingTheFile) {
  const fs::path dir = TmpDir("bad_inputs");
  const std::string reg = (dir / "register.json").string();
  WriteFileAtomic(reg, R"({"status": "maybe"})");
  ExpectBadInput([&] { ReadRegistrationJson(reg); }, reg, "status");
  const std::string not_json = (dir / "x.json").string();
  WriteFileAtomic(not_json, "{not json");
  ExpectBadInput([&] { ReadRegistrationJson(not_json); }, not_json, "JSON");
}

TEST(GeorefJson, RoundTripsPerContract) {
  const SyntheticGeoref s = MakeSyntheticGeoref(TmpDir("json"));
  GeorefOptions options;
  options.ground_height_m = s.h0;
  const GeorefResult g = Recover(s, options);
  const std::string path = (s.dir / "georef.json").string();
  WriteGeorefJson(path, g);
  const Json j = ReadJsonFile(path);
  // contract.md: crs_from_model as scale, rotation 3x3, translation, in the EPSG given.
  ASSERT_TRUE(j.contains("crs_from_model"));
  EXPECT_TRUE(j["crs_from_model"]["scale"].is_number());
  EXPECT_EQ(j["crs_from_model"]["rotation"].size(), 3u);
  EXPECT_EQ(j["crs_from_model"]["rotation"][0].size(), 3u);
  EXPECT_EQ(j["crs_from_model"]["translation"].size(), 3u);
  EXPECT_EQ(j["crs_from_model"]["epsg"], 32613);
  EXPECT_EQ(j["epsg"], 32613);
  EXPECT_TRUE(j["origin"]["lat"].is_number());
  EXPECT_EQ(j["vertical_reference"]["source"], "ground_height");
  EXPECT_EQ(j["registration"]["num_inliers"], 400);
  EXPECT_EQ(j["model_geo_offset"].size(), 3u);
  const GeorefResult back = ReadGeorefJson(path);
  EXPECT_EQ(back.epsg, g.epsg);
  const Eigen::Vector3d p(3, -4, 5);
  EXPECT_LT((back.crs_from_model * p - g.crs_from_model * p).norm(), 1e-6);
  EXPECT_LT((back.enu_from_model * p - g.enu_from_model * p).norm(), 1e-9);
  EXPECT_LT((back.Wgs84FromModel(p) - g.Wgs84FromModel(p)).norm(), 1e-9);
  EXPECT_EQ(back.crs_offset, g.crs_offset);
  WriteFileAtomic(path, R"({"crs_from_model": {"scale": -1}})");
  ExpectBadInput([&] { ReadGeorefJson(path); }, path, "crs_from_model");
}

}  // namespace
}  // namespace geoalign
