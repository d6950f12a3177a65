// The DEM as a gravity cue: a levelling off gravity by 1.5 degrees leaves the
// model's ground leaning against a DEM of the true terrain; georef measures
// the lean, weighs it against the levelling's sigma and takes it out, so the
// cameras land where they were (not height x 1.5 degrees off).
#include "georef/dem_tilt.h"

#include <cmath>
#include <filesystem>

#include <gtest/gtest.h>

#include "georef/geodesy.h"
#include "georef/georef.h"
#include "tests/georef/synthetic_georef.h"

namespace geoalign {
namespace {

namespace fs = std::filesystem;
using testing_georef::MakeSyntheticGeoref;
using testing_georef::SyntheticGeoref;

// The true ground: a 4% slope down to the south-west with gentle bumps (ENU metres).
double TrueGroundEnuZ(double e, double n) {
  return 0.04 * e + 0.025 * n + 0.6 * std::sin(e / 17.0) * std::cos(n / 23.0);
}

struct TiltedCase {
  SyntheticGeoref s;
  GeorefInputs in;
  Sim3 leveled_true_from_leveled_given;
};

// The synthetic problem with the ground above, a DEM of it, the model's
// ground points, and a levelling off by `error_deg` claiming `claimed_sigma_deg`;
// the model's ground domed by `dome_per_m` x the squared distance (ENU metres)
// from the render's centre.
TiltedCase MakeTiltedCase(const std::string& name, double error_deg, double claimed_sigma_deg,
                          double dome_per_m = 0.0) {
  TiltedCase c;
  const fs::path dir = fs::path(GEOALIGN_TEST_TMP_DIR) / ("dem_tilt_" + name);
  fs::remove_all(dir);
  c.s = MakeSyntheticGeoref(dir);
  const SyntheticGeoref& s = c.s;
  const LocalEnu enu = s.TrueEnu();
  // DEM: 2 m posts over 400 m x 400 m around the origin, UTM 13N, ellipsoidal.
  const UtmZone zone{13, true};
  const Eigen::Vector2d o = UtmFromWgs84(s.lat0, s.lon0, zone);
  const int n = 200;
  const double post = 2.0;
  const GeoTransform gt = {o.x() - 200, post, 0, o.y() + 200, 0, -post};
  std::vector<float> heights;
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) {
      const Eigen::Vector2d utm(gt[0] + (j + 0.5) * post, gt[3] - (i + 0.5) * post);
      const Eigen::Vector2d ll = Wgs84FromUtm(utm, zone);
      const Eigen::Vector3d e = enu.EnuFromWgs84(ll.x(), ll.y(), s.h0);
      heights.push_back(
          static_cast<float>(enu.Wgs84FromEnu({e.x(), e.y(), TrueGroundEnuZ(e.x(), e.y())}).z()));
    }
  }
  const std::string dem_tif = (dir / "dem.tif").string();
  WriteDemGeoTiff(dem_tif, heights, n, n, gt, "EPSG:32613");
  DemOptions dem_options;
  dem_options.vertical = "ellipsoid";
  // The levelling's error: a rotation about a horizontal axis through the
  // render's centre on the ground.
  const Eigen::Vector3d c0(s.nadir.center.x(), s.nadir.center.y(), 0);
  const Eigen::Quaterniond q(
      Eigen::AngleAxisd(error_deg * M_PI / 180, Eigen::Vector3d(0.6, 0.8, 0).normalized()));
  const Sim3 given_from_true(1.0, q, c0 - q * c0);
  c.leveled_true_from_leveled_given = given_from_true.Inverse();
  c.in = InputsOf(s);
  c.in.leveled_from_model = given_from_true * s.leveled_from_model;
  c.in.tilt_sigma_deg = claimed_sigma_deg;
  c.in.tilt_source = "flight_plane";
  c.in.dem = DemRaster::Open(dem_tif, dem_options);
  // The model's ground points under the render, in the given leveled frame.
  const Sim3 leveled_from_enu = s.enu_from_leveled.Inverse();
  const Eigen::Vector3d center_enu =
      s.enu_from_leveled * Eigen::Vector3d(s.nadir.center.x(), s.nadir.center.y(), 0);
  for (int a = 0; a < 60; ++a) {
    for (int b = 0; b < 45; ++b) {
      const Eigen::Vector2d xy = s.nadir.ModelFromPixel(
          Eigen::Vector2d(s.nadir.width * (a + 0.5) / 60, s.nadir.height * (b + 0.5) / 45));
      const Eigen::Vector3d e = s.enu_from_leveled * Eigen::Vector3d(xy.x(), xy.y(), 0);
      const double dome = dome_per_m * (e - center_enu).head<2>().squaredNorm();
      const Eigen::Vector3d p_true =
          leveled_from_enu * Eigen::Vector3d(e.x(), e.y(), TrueGroundEnuZ(e.x(), e.y()) + dome);
      c.in.points_leveled.push_back(given_from_true * p_true);
    }
  }
  return c;
}

double WorstCameraErrorM(const TiltedCase& c, const GeorefResult& g) {
  const LocalEnu truth = c.s.TrueEnu();
  double worst = 0;
  for (size_t i = 0; i < c.s.images_in_model.size(); ++i) {
    const Eigen::Vector3d llh = g.Wgs84FromModel(CameraCenter(c.s.images_in_model[i]));
    const Eigen::Vector3d got = truth.EnuFromWgs84(llh.x(), llh.y(), llh.z());
    worst = std::max(worst, (got - c.s.camera_centers_enu[i]).head<2>().norm());
  }
  return worst;
}

TEST(DemTilt, TakesOutALevellingErrorTheDemSees) {
  const TiltedCase c = MakeTiltedCase("error", 1.5, 1.0);
  const auto satellite = GeoRaster::Open(c.s.satellite_tif);
  GeorefOptions off;
  off.dem_tilt.enabled = false;
  const GeorefResult before = ComputeGeoref(c.in, *satellite, off);
  const GeorefResult after = ComputeGeoref(c.in, *satellite, GeorefOptions{});
  const double worst_before = WorstCameraErrorM(c, before);
  const double worst_after = WorstCameraErrorM(c, after);
  std::printf("dem tilt: lean %.3f deg (sigma %.3f), weight %.3f; worst camera %.2f m -> %.2f m\n",
              after.dem_tilt.tilt_deg, after.dem_tilt.sigma_deg, after.dem_tilt.weight,
              worst_before, worst_after);
  EXPECT_EQ(before.dem_tilt.status, "unused");
  ASSERT_EQ(after.dem_tilt.status, "ok") << after.dem_tilt.reason;
  EXPECT_NEAR(after.dem_tilt.tilt_deg, 1.5, 0.1);
  EXPECT_GT(worst_before, 0.9);  // 40-60 m up x 1.5 degrees
  EXPECT_LT(worst_after, 0.25);
  EXPECT_FALSE(after.dem_tilt.disagrees);
  EXPECT_EQ(after.uncertainty.tilt_source, "flight_plane+dem");
  EXPECT_LT(after.uncertainty.tilt_sigma_deg, 0.3);
  EXPECT_GT(after.dem_tilt.sigma_deg, 0.0);
  // The workspace's readers map model_leveled/ through leveled_from_model:
  // it stays level.json's, and the cameras taken that way (as export and
  // merge do) get the correction too, in WGS84 and through crs_from_model.
  EXPECT_TRUE(after.leveled_from_model.ToMatrix4().isApprox(c.in.leveled_from_model.ToMatrix4()));
  const LocalEnu truth = c.s.TrueEnu();
  for (size_t i = 0; i < c.s.images_in_model.size(); ++i) {
    const Eigen::Vector3d in_files = c.in.leveled_from_model * CameraCenter(c.s.images_in_model[i]);
    const Eigen::Vector3d model = after.leveled_from_model.Inverse() * in_files;
    const Eigen::Vector3d e = after.enu_from_model * model;
    const Eigen::Vector3d t = truth.Wgs84FromEnu(c.s.camera_centers_enu[i]);
    const Eigen::Vector3d got =
        truth.EnuFromWgs84(after.Enu().Wgs84FromEnu(e).x(), after.Enu().Wgs84FromEnu(e).y(), t.z());
    EXPECT_LT((got - c.s.camera_centers_enu[i]).head<2>().norm(), 0.25) << i;
    const Eigen::Vector2d utm = UtmFromWgs84(t.x(), t.y(), {13, true});
    EXPECT_LT(((after.crs_from_model * model).head<2>() - utm).norm(), 0.25) << i;
  }
  // georef.json states the cue.
  const Json j = GeorefJsonFromResult(after);
  EXPECT_EQ(j["vertical_reference"]["dem"]["tilt"]["status"], "ok") << j.dump();
}

TEST(DemTilt, AConfidentLevellingTheDemContradictsIsAWarning) {
  const TiltedCase c = MakeTiltedCase("disagree", 1.5, 0.05);
  const auto satellite = GeoRaster::Open(c.s.satellite_tif);
  const GeorefResult g = ComputeGeoref(c.in, *satellite, GeorefOptions{});
  ASSERT_EQ(g.dem_tilt.status, "ok");
  EXPECT_TRUE(g.dem_tilt.disagrees);
  bool warned = false;
  for (const std::string& w : g.warnings) warned |= w.find("against the DEM") != std::string::npos;
  EXPECT_TRUE(warned);
}

TEST(DemTilt, FitIsRobustToTreesAndNeedsEnoughPoints) {
  // A flat ground with 20% of the points 8-15 m up (canopy): no lean found.
  std::vector<GroundHeightDifference> d;
  for (int i = 0; i < 40; ++i) {
    for (int j = 0; j < 40; ++j) {
      const double canopy = (i * 7 + j * 3) % 5 == 0 ? 8.0 + (i % 8) : 0.0;
      d.push_back({Eigen::Vector2d(5.0 * i, 5.0 * j), 3.0 + canopy + 0.1 * std::sin(i * j)});
    }
  }
  const DemTiltReport r = FitDemTilt(d, 1.0, DemTiltOptions{});
  ASSERT_EQ(r.status, "ok") << r.reason;
  EXPECT_LT(r.tilt_deg, 0.1);
  EXPECT_NEAR(r.offset_m, 3.0, 0.3);
  d.resize(10);
  EXPECT_EQ(FitDemTilt(d, 1.0, DemTiltOptions{}).status, "unused");
}

// A dome of the model's ground against the DEM measures the k1 error, and
// through the lens profile the cameras' spread error: a dome of 1e-3 / m
// (1 m at 32 m from the centre of this small footprint) with a profile of spread_per_k1
// -1.5 and dome_per_k1 0.05 / model unit gives spread_per_k1 / dome_per_k1 x
// dome x metres per unit, weighed against the profile's 5% prior.
TEST(DemTilt, TheDomeOfTheGroundMeasuresTheCamerasSpread) {
  const double dome = 1e-3;
  TiltedCase c = MakeTiltedCase("dome", 0.0, 0.1, dome);
  c.in.camera_spread_sigma_rel = 0.05;
  c.in.spread_per_k1 = -1.5;
  c.in.dome_per_k1 = 0.05;
  const auto satellite = GeoRaster::Open(c.s.satellite_tif);
  const GeorefResult g = ComputeGeoref(c.in, *satellite, GeorefOptions{});
  ASSERT_EQ(g.dem_tilt.status, "ok") << g.dem_tilt.reason;
  EXPECT_NEAR(g.dem_tilt.dome_per_m, dome, 0.05 * dome);
  EXPECT_GT(g.dem_tilt.dome_sigma_per_m, 0.0);
  EXPECT_LT(g.dem_tilt.dome_sigma_per_m, 0.5 * dome);  // the bumps are in the DEM too
  // The dome does not read as a lean.
  EXPECT_LT(g.dem_tilt.tilt_deg, 0.05);
  const GeorefUncertainty& u = g.uncertainty;
  ASSERT_TRUE(u.camera_spread_dem_rel.has_value());
  const double m_per_unit = g.enu_from_model.scale;
  const double per_dome = c.in.spread_per_k1 / c.in.dome_per_k1;
  EXPECT_NEAR(*u.camera_spread_dem_rel, per_dome * g.dem_tilt.dome_per_m * m_per_unit, 1e-12);
  EXPECT_NEAR(u.camera_spread_dem_sigma_rel,
              std::abs(per_dome) * g.dem_tilt.dome_sigma_per_m * m_per_unit, 1e-12);
  const double wp = 1.0 / (0.05 * 0.05);
  const double wd = 1.0 / (u.camera_spread_dem_sigma_rel * u.camera_spread_dem_sigma_rel);
  EXPECT_NEAR(u.camera_spread_correction_rel, wd * *u.camera_spread_dem_rel / (wp + wd), 1e-12);
  EXPECT_NEAR(u.camera_spread_sigma_rel, 1.0 / std::sqrt(wp + wd), 1e-12);
  EXPECT_LT(u.camera_spread_sigma_rel, 0.05);
  // Without the profile's dome rate there is no measurement.
  c.in.dome_per_k1 = 0.0;
  const GeorefResult no_rate = ComputeGeoref(c.in, *satellite, GeorefOptions{});
  EXPECT_FALSE(no_rate.uncertainty.camera_spread_dem_rel.has_value());
  EXPECT_DOUBLE_EQ(no_rate.uncertainty.camera_spread_correction_rel, 0.0);
  EXPECT_DOUBLE_EQ(no_rate.uncertainty.camera_spread_sigma_rel, 0.05);
  // It survives georef.json.
  const fs::path path = fs::path(GEOALIGN_TEST_TMP_DIR) / "dem_tilt_dome" / "georef.json";
  WriteGeorefJson(path.string(), g);
  const GeorefResult back = ReadGeorefJson(path.string());
  ASSERT_TRUE(back.uncertainty.camera_spread_dem_rel.has_value());
  EXPECT_NEAR(*back.uncertainty.camera_spread_dem_rel, *u.camera_spread_dem_rel, 1e-12);
  EXPECT_NEAR(back.uncertainty.camera_spread_dem_sigma_rel, u.camera_spread_dem_sigma_rel, 1e-12);
}

// The dome's fit on noisy differences: within three of its sigmas of the
// truth, its sigma no smaller than the DEM's systematic error shaped as a
// dome, and zero dome found on a plane.
TEST(DemTilt, DomeFitOnNoisyDifferences) {
  std::vector<GroundHeightDifference> d;
  const double dome = 3e-5;
  double r2_mean = 0;
  std::vector<double> r2s;
  for (int i = 0; i < 50; ++i) {
    for (int j = 0; j < 50; ++j) {
      const Eigen::Vector2d x(6.0 * i - 147.0, 6.0 * j - 147.0);
      const double noise = 0.2 * std::sin(12.9898 * i + 78.233 * j) * std::cos(3.1 * i * j);
      d.push_back(
          {x + Eigen::Vector2d(500, -200), 1.0 + 0.01 * x.x() + dome * x.squaredNorm() + noise});
      r2s.push_back(x.squaredNorm());
      r2_mean += x.squaredNorm();
    }
  }
  r2_mean /= static_cast<double>(r2s.size());
  double r2_var = 0;
  for (double r2 : r2s) r2_var += (r2 - r2_mean) * (r2 - r2_mean);
  const double floor = DemTiltOptions{}.dem_systematic_sigma_m / std::sqrt(r2_var / r2s.size());
  const DemTiltReport r = FitDemTilt(d, 1.0, DemTiltOptions{});
  ASSERT_EQ(r.status, "ok") << r.reason;
  EXPECT_GE(r.dome_sigma_per_m, floor);
  EXPECT_LT(r.dome_sigma_per_m, 1.2 * floor);
  EXPECT_LT(std::abs(r.dome_per_m - dome), 3.0 * r.dome_sigma_per_m);
  EXPECT_NEAR(r.dome_per_m, dome, 0.05 * dome);  // the noise alone is small
  for (auto& g : d)
    g.model_minus_dem_m -= dome * (g.east_north - Eigen::Vector2d(500, -200)).squaredNorm();
  const DemTiltReport flat = FitDemTilt(d, 1.0, DemTiltOptions{});
  EXPECT_LT(std::abs(flat.dome_per_m), 0.05 * dome);
}

}  // namespace
}  // namespace geoalign
