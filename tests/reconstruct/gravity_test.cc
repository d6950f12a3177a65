// Up from gravity (flight plane, GPS vertical, DJI gimbal) against generated
// flights with known truth: a level flight over ground sloping 4 degrees (the
// Brighton case), noisy EXIF altitudes over a small flight (the synth `test`
// case), gimbal-only photos, a collinear flight, an orbit at 270 m without
// GPS, GPS altitudes drifting along the flight, a terrain-following flight
// and cues that disagree.
#include "reconstruct/gravity.h"

#include <random>

#include <gtest/gtest.h>

#include "core/gimbal.h"
#include "reconstruct/gps_prior.h"

namespace geoalign {
namespace {

double AngleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return DegFromRad(std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)));
}

Eigen::Matrix3d Rx(double deg) {
  return Eigen::AngleAxisd(RadFromDeg(deg), Eigen::Vector3d::UnitX()).toRotationMatrix();
}
Eigen::Matrix3d Ry(double deg) {
  return Eigen::AngleAxisd(RadFromDeg(deg), Eigen::Vector3d::UnitY()).toRotationMatrix();
}

// A flight in ENU metres at the origin below: camera centres, their GPS
// fixes, rotations and the ground's points, then all of it in an arbitrary
// SfM frame (model_from_enu).
struct Flight {
  std::vector<Eigen::Vector3d> points_model, centers_model, axes_model, lla;
  std::vector<GimbalObservation> gimbal;
  // The true attitudes as a DJI gimbal reports them (core/gimbal.h: what
  // synth writes).
  std::vector<GimbalObservation> gimbal_true;
  Sim3 model_from_enu;
  Eigen::Vector3d up_model;  // truth
};

struct FlightSpec {
  int strips = 3, per_strip = 6;
  double strip_spacing_m = 40.0, shot_spacing_m = 22.0, height_m = 40.0;
  double slope_deg = 4.0, downhill_azimuth_deg = 140.0;
  double gps_noise_m = 1.5, altitude_noise_m = 0.1, attitude_noise_deg = 1.0;
  // An orbit of strips x per_strip photos at `orbit_radius_m` instead of the grid.
  bool orbit = false;
  double orbit_radius_m = 150.0;
  // The true camera heights scatter by `hold_noise_m` about the flight
  // altitude (an altitude hold's error); GPS altitudes drift linearly by
  // `gps_drift_m` from the first photo to the last (on top of the noise);
  // a hill of `hill_m` at the centre; `terrain_following` flies at
  // height_m above the ground under each photo.
  double hold_noise_m = 0.0, gps_drift_m = 0.0, hill_m = 0.0;
  bool terrain_following = false;
  uint64_t seed = 1;
};

constexpr double kLat0 = 46.8426, kLon0 = -91.994;

Flight MakeFlight(const FlightSpec& spec) {
  std::mt19937_64 rng(spec.seed);
  std::normal_distribution<double> n01(0, 1);
  Flight f;
  f.model_from_enu = Sim3(
      0.12, Eigen::Quaterniond(Eigen::AngleAxisd(2.0, Eigen::Vector3d(0.3, -1, 0.6).normalized())),
      Eigen::Vector3d(4, -2, 9));
  f.up_model = f.model_from_enu.rotation * Eigen::Vector3d::UnitZ();
  const Rigid3 enu_from_ecef = EnuFromEcef(kLat0, kLon0, 0.0);
  const double az = RadFromDeg(spec.downhill_azimuth_deg);
  const Eigen::Vector2d downhill(std::sin(az), std::cos(az));
  auto ground_z = [&](const Eigen::Vector2d& xy) {
    return -std::tan(RadFromDeg(spec.slope_deg)) * downhill.dot(xy) +
           spec.hill_m * std::exp(-xy.squaredNorm() / (2.0 * 40.0 * 40.0));
  };
  // Photos on strips (GPS fixes in degrees: ~ metres / 111 km).
  const double m_per_deg_lat = 111200.0, m_per_deg_lon = 111200.0 * std::cos(RadFromDeg(kLat0));
  const int num_photos = spec.strips * spec.per_strip;
  for (int s = 0; s < spec.strips; ++s) {
    for (int k = 0; k < spec.per_strip; ++k) {
      const int index = s * spec.per_strip + k;
      double east = (s - (spec.strips - 1) / 2.0) * spec.strip_spacing_m;
      double north = (k - (spec.per_strip - 1) / 2.0) * spec.shot_spacing_m;
      if (spec.orbit) {
        const double a = RadFromDeg(360.0 * index / num_photos);
        east = spec.orbit_radius_m * std::cos(a), north = spec.orbit_radius_m * std::sin(a);
      }
      const double lat = kLat0 + north / m_per_deg_lat, lon = kLon0 + east / m_per_deg_lon;
      // (Draws only when asked for: the other flights keep their noise.)
      const double height = spec.height_m +
                            (spec.hold_noise_m > 0 ? spec.hold_noise_m * n01(rng) : 0.0) +
                            (spec.terrain_following ? ground_z({east, north}) : 0.0);
      const Eigen::Vector3d c = enu_from_ecef * EcefFromLla(lat, lon, height);
      const double drift = spec.gps_drift_m * index / std::max(1, num_photos - 1);
      f.lla.emplace_back(lat + spec.gps_noise_m * n01(rng) / m_per_deg_lat,
                         lon + spec.gps_noise_m * n01(rng) / m_per_deg_lon,
                         height + drift + spec.altitude_noise_m * n01(rng));
      f.centers_model.push_back(f.model_from_enu * c);
      // Looking down (camera z = -Up), image top towards north, then the
      // gimbal's small error.
      Eigen::Matrix3d enu_from_camera;
      enu_from_camera.col(0) = Eigen::Vector3d(1, 0, 0);
      enu_from_camera.col(1) = Eigen::Vector3d(0, -1, 0);
      enu_from_camera.col(2) = Eigen::Vector3d(0, 0, -1);
      const Eigen::Matrix3d noise =
          Rx(spec.attitude_noise_deg * n01(rng)) * Ry(spec.attitude_noise_deg * n01(rng));
      enu_from_camera = noise * enu_from_camera;
      const Eigen::Quaterniond cam_from_model(
          (f.model_from_enu.rotation.toRotationMatrix() * enu_from_camera).transpose());
      f.axes_model.push_back(cam_from_model.conjugate() * Eigen::Vector3d::UnitZ());
      f.gimbal.push_back({cam_from_model, -90.0, 0.0});  // what the DJI XMP says
      const GimbalAngles angles = GimbalAnglesFromEnuFromCamera(enu_from_camera);
      f.gimbal_true.push_back({cam_from_model, angles.pitch_deg, angles.roll_deg});
    }
  }
  const double reach = spec.orbit ? spec.orbit_radius_m + 50.0 : 70.0;
  std::uniform_real_distribution<double> u(-reach, reach);
  for (int i = 0; i < 3000; ++i) {
    const Eigen::Vector2d xy(u(rng), u(rng));
    f.points_model.push_back(f.model_from_enu *
                             Eigen::Vector3d(xy.x(), xy.y(), ground_z(xy) + 0.05 * n01(rng)));
  }
  return f;
}

// Levelled camera heights: range over horizontal extent.
double HeightRangeOverExtent(const Flight& f, const Sim3& leveled_from_model) {
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e300), hi = -lo;
  for (const auto& c : f.centers_model) {
    lo = lo.cwiseMin(leveled_from_model * c);
    hi = hi.cwiseMax(leveled_from_model * c);
  }
  return (hi.z() - lo.z()) / (hi - lo).head<2>().norm();
}

std::vector<Eigen::Vector3d> Inliers(const GroundPlaneReport& g,
                                     const std::vector<Eigen::Vector3d>& p) {
  std::vector<Eigen::Vector3d> in;
  for (size_t i = 0; i < p.size(); ++i) {
    if (g.inlier_mask[i]) in.push_back(p[i]);
  }
  return in;
}

TEST(Gravity, LevelFlightOverSlopingGroundIsLevelledOnTheGpsVertical) {
  const Flight f = MakeFlight({});
  const GroundPlaneReport ground = FitGroundPlane(f.points_model, f.centers_model, f.axes_model);
  ASSERT_TRUE(ground.success) << ground.reason;
  EXPECT_NEAR(AngleDeg(ground.plane.head<3>(), f.up_model), 4.0, 0.2);  // the slope

  const GravityEstimate gps = GravityFromGps(f.centers_model, f.lla, 0.3);
  ASSERT_TRUE(gps.success) << gps.reason;
  EXPECT_LT(AngleDeg(gps.up_model, f.up_model), 0.2);
  EXPECT_LT(gps.sigma_deg, 0.2);
  EXPECT_GT(gps.sigma_deg, 0.0);
  EXPECT_EQ(gps.num_cameras, 18);

  const GravityEstimate none = GravityFromGimbal({}, 18);
  EXPECT_FALSE(none.success);
  const LevelingReport level =
      ChooseLeveling(ground, Inliers(ground, f.points_model), {gps, none}, LevelUp::kAuto);
  ASSERT_TRUE(level.success) << level.reason;
  EXPECT_EQ(level.up_source, "gps_vertical");
  const Sim3& l = level.leveled_from_model;
  EXPECT_LT(AngleDeg(l.rotation * f.up_model, Eigen::Vector3d::UnitZ()), 0.2);
  EXPECT_LT(HeightRangeOverExtent(f, l), 0.01);
  EXPECT_NEAR(level.ground_slope_deg, 4.0, 0.3);
  // The ground falls towards azimuth 140 deg: the levelled downhill direction
  // back in ENU.
  const Eigen::Vector3d downhill_enu =
      (f.model_from_enu.rotation.conjugate() * l.rotation.conjugate()) *
      Eigen::Vector3d(level.ground_downhill_leveled.x(), level.ground_downhill_leveled.y(), 0);
  EXPECT_NEAR(WrapDegrees360(DegFromRad(std::atan2(downhill_enu.x(), downhill_enu.y()))), 140.0,
              5.0);
  // Ground through Z = 0 at its centroid, cameras 40 m (x 0.12) above it.
  double mean_z = 0;
  for (const auto& p : f.points_model) mean_z += (l * p).z();
  EXPECT_NEAR(mean_z / f.points_model.size(), 0.0, 0.05 * 0.12 * 40);
  for (const auto& c : f.centers_model) EXPECT_NEAR((l * c).z(), 0.12 * 40, 0.12 * 6);

  // Levelled on the ground normal instead, the flight is tilted by the slope.
  const LevelingReport on_ground =
      ChooseLeveling(ground, Inliers(ground, f.points_model), {gps, none}, LevelUp::kGroundNormal);
  EXPECT_EQ(on_ground.up_source, "ground_normal");
  EXPECT_GT(HeightRangeOverExtent(f, on_ground.leveled_from_model), 0.05);
  EXPECT_LT(on_ground.ground_slope_deg, 1e-6);
}

TEST(Gravity, NoisyAltitudesOverASmallFlightFallBackToTheGroundNormal) {
  FlightSpec spec;  // like the synth `test` preset: EXIF altitudes +- 3 m
  spec.strips = 3, spec.per_strip = 5, spec.strip_spacing_m = 27, spec.shot_spacing_m = 14;
  spec.altitude_noise_m = 3.0, spec.gps_noise_m = 2.0, spec.slope_deg = 0.0, spec.seed = 5;
  const Flight f = MakeFlight(spec);
  const GroundPlaneReport ground = FitGroundPlane(f.points_model, f.centers_model, f.axes_model);
  ASSERT_TRUE(ground.success) << ground.reason;
  const GravityEstimate gps = GravityFromGps(f.centers_model, f.lla, 0.3);
  EXPECT_FALSE(gps.success);
  EXPECT_GT(gps.sigma_deg, 0.5);
  EXPECT_NE(gps.reason.find("uncertain"), std::string::npos) << gps.reason;
  const LevelingReport level = ChooseLeveling(ground, Inliers(ground, f.points_model),
                                              {gps, GravityFromGimbal({}, 15)}, LevelUp::kAuto);
  ASSERT_TRUE(level.success);
  EXPECT_EQ(level.up_source, "ground_normal");
  EXPECT_LT(AngleDeg(level.leveled_from_model.rotation * f.up_model, Eigen::Vector3d::UnitZ()),
            0.3);
}

TEST(Gravity, GimbalGivesUpWhenGpsCannot) {
  FlightSpec spec;
  spec.seed = 9;
  const Flight f = MakeFlight(spec);
  const GravityEstimate gimbal = GravityFromGimbal(f.gimbal, 18);
  ASSERT_TRUE(gimbal.success) << gimbal.reason;
  EXPECT_LT(AngleDeg(gimbal.up_model, f.up_model), 0.8);  // 1 deg per photo, 18 photos
  EXPECT_NEAR(gimbal.rms_residual, 1.4, 0.7);             // two axes of 1 deg
  const GroundPlaneReport ground = FitGroundPlane(f.points_model, f.centers_model, f.axes_model);
  ASSERT_TRUE(ground.success);
  GravityEstimate no_gps;
  no_gps.reason = "no GPS";
  const LevelingReport level =
      ChooseLeveling(ground, Inliers(ground, f.points_model), {no_gps, gimbal}, LevelUp::kAuto);
  EXPECT_EQ(level.up_source, "gimbal");
  EXPECT_LT(HeightRangeOverExtent(f, level.leveled_from_model), 0.02);
  // Both: combined, their disagreement reported.
  const LevelingReport both =
      ChooseLeveling(ground, Inliers(ground, f.points_model),
                     {GravityFromGps(f.centers_model, f.lla, 0.3), gimbal}, LevelUp::kAuto);
  EXPECT_EQ(both.up_source, "gps_vertical+gimbal");
  EXPECT_FALSE(both.cues_disagree);
  EXPECT_LT(both.tilt_sigma_deg, gimbal.sigma_deg);
  EXPECT_GE(both.gravity_disagreement_deg, 0.0);
  EXPECT_LT(both.gravity_disagreement_deg, 1.0);
  // Too few photos with gimbal data.
  std::vector<GimbalObservation> few(f.gimbal.begin(), f.gimbal.begin() + 10);
  EXPECT_FALSE(GravityFromGimbal(few, 18).success);
}

TEST(Gravity, GimbalReadsBackTheAttitudesDjiAnglesDescribe) {
  // Each photo's true attitude (1 degree of tilt noise about both horizontal
  // axes) written as DJI angles: pitch near -90, roll the sideways tilt.
  // The cue finds up to the angles' rounding, the residual is nothing.
  FlightSpec spec;
  spec.seed = 9;
  const Flight f = MakeFlight(spec);
  double max_roll = 0.0;
  for (const GimbalObservation& o : f.gimbal_true) {
    EXPECT_NEAR(o.pitch_deg, -90.0, 5.0);
    max_roll = std::max(max_roll, std::abs(o.roll_deg));
  }
  EXPECT_GT(max_roll, 0.5);  // the sideways tilts are in the roll
  EXPECT_LT(max_roll, 5.0);
  const GravityEstimate gimbal = GravityFromGimbal(f.gimbal_true, 18);
  ASSERT_TRUE(gimbal.success) << gimbal.reason;
  EXPECT_LT(AngleDeg(gimbal.up_model, f.up_model), 1e-6);
  EXPECT_LT(gimbal.rms_residual, 1e-6);
}

TEST(Gravity, CollinearFlightHasNoGpsVertical) {
  FlightSpec spec;
  // One strip: GPS noise of 0.3 m is all the width there is.
  spec.strips = 1, spec.per_strip = 12, spec.gps_noise_m = 0.3, spec.seed = 4;
  const Flight f = MakeFlight(spec);
  const GravityEstimate gps = GravityFromGps(f.centers_model, f.lla, 0.3);
  EXPECT_FALSE(gps.success);
  EXPECT_GT(gps.sigma_deg, 0.5) << gps.reason;
}

// The case: an orbit flown 270 m above ground sloping 2.5 degrees,
// no GPS. The ground normal alone is the slope off; the flight plane is level.
TEST(Gravity, OrbitAt270mOverSlopingGroundIsLevelledOnTheFlightPlaneWithoutGps) {
  FlightSpec spec;
  spec.orbit = true, spec.strips = 5, spec.per_strip = 6, spec.height_m = 270.0;
  spec.orbit_radius_m = 120.0, spec.slope_deg = 2.5, spec.hold_noise_m = 0.5, spec.seed = 11;
  const Flight f = MakeFlight(spec);
  const GroundPlaneReport ground = FitGroundPlane(f.points_model, f.centers_model, f.axes_model);
  ASSERT_TRUE(ground.success) << ground.reason;
  const GravityEstimate plane = GravityFromFlightPlane(f.centers_model, ground.plane);
  ASSERT_TRUE(plane.success) << plane.reason;
  EXPECT_EQ(plane.num_cameras, 30);
  EXPECT_LT(AngleDeg(plane.up_model, f.up_model), 0.3);
  EXPECT_GT(plane.sigma_deg, 0.0);
  EXPECT_LT(plane.sigma_deg, 0.5);
  GravityEstimate no_gps, no_gimbal;
  no_gps.source = "gps_vertical", no_gimbal.source = "gimbal";
  const LevelingReport level = ChooseLeveling(ground, Inliers(ground, f.points_model),
                                              {plane, no_gps, no_gimbal}, LevelUp::kAuto);
  ASSERT_TRUE(level.success);
  EXPECT_EQ(level.up_source, "flight_plane");
  const double tilt =
      AngleDeg(level.leveled_from_model.rotation * f.up_model, Eigen::Vector3d::UnitZ());
  EXPECT_LT(tilt, 0.3);
  EXPECT_NEAR(level.ground_slope_deg, 2.5, 0.3);
  // Its error (tilt x 270 m) within 3 sigma of what the levelling claims.
  EXPECT_LT(tilt, 3.0 * level.tilt_sigma_deg + 1e-9) << level.tilt_sigma_deg;
  // The ground normal is 2.5 degrees off, and says so through its sigma.
  const LevelingReport ground_only =
      ChooseLeveling(ground, Inliers(ground, f.points_model), {no_gps, no_gimbal}, LevelUp::kAuto);
  EXPECT_EQ(ground_only.up_source, "ground_normal");
  EXPECT_NEAR(
      AngleDeg(ground_only.leveled_from_model.rotation * f.up_model, Eigen::Vector3d::UnitZ()), 2.5,
      0.3);
  EXPECT_DOUBLE_EQ(ground_only.tilt_sigma_deg, GravityOptions().ground_normal_sigma_deg);
  ASSERT_FALSE(ground_only.warnings.empty());
  EXPECT_NE(ground_only.warnings.back().find("ground normal"), std::string::npos);
}

// A flight that follows the terrain over a hill, and one that descends, were
// not held at one altitude: the flight plane is refused, not trusted.
TEST(Gravity, FlightsNotHeldLevelHaveNoFlightPlane) {
  FlightSpec hill;
  hill.hill_m = 25.0, hill.terrain_following = true, hill.slope_deg = 0.0, hill.seed = 2;
  const Flight f = MakeFlight(hill);
  const GroundPlaneReport ground = FitGroundPlane(f.points_model, f.centers_model, f.axes_model);
  ASSERT_TRUE(ground.success) << ground.reason;
  const GravityEstimate plane = GravityFromFlightPlane(f.centers_model, ground.plane);
  EXPECT_FALSE(plane.success);
  EXPECT_NE(plane.reason.find("not"), std::string::npos) << plane.reason;

  // A grid descending from 60 m to 20 m photo by photo lies on a plane, but
  // one far steeper than ground under a survey; a descending orbit (a helix)
  // on none.
  FlightSpec level_spec;
  level_spec.seed = 3;
  Flight d = MakeFlight(level_spec);
  const Eigen::Vector3d up = d.up_model.normalized();
  for (size_t i = 0; i < d.centers_model.size(); ++i) {
    d.centers_model[i] += up * 0.12 * (20.0 - 40.0 * i / (d.centers_model.size() - 1.0));
  }
  const GroundPlaneReport g2 = FitGroundPlane(d.points_model, d.centers_model, d.axes_model);
  ASSERT_TRUE(g2.success) << g2.reason;
  const GravityEstimate descending = GravityFromFlightPlane(d.centers_model, g2.plane);
  EXPECT_FALSE(descending.success);
  EXPECT_NE(descending.reason.find("descending"), std::string::npos) << descending.reason;
  FlightSpec orbit;
  orbit.orbit = true, orbit.strips = 4, orbit.per_strip = 6, orbit.height_m = 120.0;
  orbit.orbit_radius_m = 100.0, orbit.seed = 6;
  Flight h = MakeFlight(orbit);
  const Eigen::Vector3d up_h = h.up_model.normalized();
  for (size_t i = 0; i < h.centers_model.size(); ++i) {
    h.centers_model[i] += up_h * 0.12 * (-30.0 * i / (h.centers_model.size() - 1.0));
  }
  const GroundPlaneReport g4 = FitGroundPlane(h.points_model, h.centers_model, h.axes_model);
  ASSERT_TRUE(g4.success) << g4.reason;
  EXPECT_FALSE(GravityFromFlightPlane(h.centers_model, g4.plane).success);

  // One strip cannot say which way its plane tilts across it.
  FlightSpec line;
  line.strips = 1, line.per_strip = 12, line.seed = 4, line.hold_noise_m = 0.2;
  const Flight l = MakeFlight(line);
  const GroundPlaneReport g3 = FitGroundPlane(l.points_model, l.centers_model, l.axes_model);
  ASSERT_TRUE(g3.success) << g3.reason;
  EXPECT_FALSE(GravityFromFlightPlane(l.centers_model, g3.plane).success);
}

// GNSS heights scatter more than GNSS positions: on a small flight whose
// heights happen to fit well, the positions' scatter (x 1.5) is the floor of
// the heights', so the GPS vertical does not claim more than that allows.
TEST(Gravity, GnssHeightsAreNoSharperThanTheirPositionsAllow) {
  FlightSpec spec;
  spec.strips = 4, spec.per_strip = 7, spec.height_m = 300.0, spec.strip_spacing_m = 90.0;
  spec.shot_spacing_m = 60.0, spec.slope_deg = 1.0;
  spec.gps_noise_m = 3.0, spec.altitude_noise_m = 0.05, spec.seed = 5;
  const Flight exact_heights = MakeFlight(spec);
  const GravityEstimate heights_alone =
      GravityFromGps(exact_heights.centers_model, exact_heights.lla, 0.0, GravityOptions{});
  const GravityEstimate floored =
      GravityFromGps(exact_heights.centers_model, exact_heights.lla, 0.0, GravityOptions{}, 1.5);
  ASSERT_TRUE(heights_alone.success) << heights_alone.reason;
  ASSERT_TRUE(floored.success) << floored.reason;
  EXPECT_GT(floored.sigma_deg, 10.0 * heights_alone.sigma_deg);
  // The same as heights that really scatter 1.5 x 3 m would claim.
  spec.altitude_noise_m = 4.5;
  const Flight noisy = MakeFlight(spec);
  const GravityEstimate scattered = GravityFromGps(noisy.centers_model, noisy.lla, 0.0);
  ASSERT_TRUE(scattered.success) << scattered.reason;
  EXPECT_NEAR(floored.sigma_deg, scattered.sigma_deg, 0.35 * scattered.sigma_deg);
  // Heights that scatter more than the floor keep their own.
  const GravityEstimate own =
      GravityFromGps(noisy.centers_model, noisy.lla, 0.0, GravityOptions{}, 0.5);
  EXPECT_DOUBLE_EQ(own.sigma_deg, scattered.sigma_deg);
}

// GPS altitudes that drift 3 m along a 310 m grid: independent noise alone
// would claim a few hundredths of a degree; the drift model's sigma covers
// the tilt the drift really makes.
TEST(Gravity, DriftingGpsAltitudesAreWorthWhatTheirDriftSays) {
  FlightSpec spec;
  spec.strips = 4, spec.per_strip = 7, spec.height_m = 310.0, spec.strip_spacing_m = 90.0;
  spec.shot_spacing_m = 60.0, spec.altitude_noise_m = 0.3, spec.gps_drift_m = 3.0;
  spec.slope_deg = 1.0, spec.seed = 21;
  const Flight f = MakeFlight(spec);
  const GravityEstimate naive = GravityFromGps(f.centers_model, f.lla, 0.0);
  const GravityEstimate drift = GravityFromGps(f.centers_model, f.lla, 2.0);
  ASSERT_TRUE(naive.success) << naive.reason;
  ASSERT_TRUE(drift.success) << drift.reason;
  const double error = AngleDeg(drift.up_model, f.up_model);
  EXPECT_GT(error, 3.0 * naive.sigma_deg) << "the drift tilts the GPS vertical";
  EXPECT_LT(error, 2.0 * drift.sigma_deg) << drift.sigma_deg;
  // The flight plane does not drift; combined, the result is nearer the truth
  // than the GPS vertical and its sigma smaller than either.
  const GroundPlaneReport ground = FitGroundPlane(f.points_model, f.centers_model, f.axes_model);
  ASSERT_TRUE(ground.success) << ground.reason;
  const GravityEstimate plane = GravityFromFlightPlane(f.centers_model, ground.plane);
  ASSERT_TRUE(plane.success) << plane.reason;
  const LevelingReport level =
      ChooseLeveling(ground, Inliers(ground, f.points_model), {plane, drift}, LevelUp::kAuto);
  EXPECT_EQ(level.up_source, "flight_plane+gps_vertical");
  EXPECT_LT(AngleDeg(level.up_model, f.up_model), error);
  EXPECT_LT(level.tilt_sigma_deg, std::min(plane.sigma_deg, drift.sigma_deg));
}

// A gimbal 4 degrees off its calibration against a level flight plane: the
// disagreement is named and the error bar widened to cover it.
TEST(Gravity, CuesThatDisagreeAreNamedAndWidenTheErrorBar) {
  FlightSpec spec;
  spec.seed = 13, spec.hold_noise_m = 0.1;
  Flight f = MakeFlight(spec);
  for (auto& g : f.gimbal) g.pitch_deg = -86.0;  // a pitch offset of 4 degrees
  const GroundPlaneReport ground = FitGroundPlane(f.points_model, f.centers_model, f.axes_model);
  ASSERT_TRUE(ground.success) << ground.reason;
  const GravityEstimate plane = GravityFromFlightPlane(f.centers_model, ground.plane);
  const GravityEstimate gimbal = GravityFromGimbal(f.gimbal, 18);
  ASSERT_TRUE(plane.success) << plane.reason;
  ASSERT_TRUE(gimbal.success) << gimbal.reason;
  const LevelingReport level =
      ChooseLeveling(ground, Inliers(ground, f.points_model), {plane, gimbal}, LevelUp::kAuto);
  EXPECT_TRUE(level.cues_disagree);
  EXPECT_NEAR(level.gravity_disagreement_deg, 4.0, 1.0);
  bool named = false;
  for (const auto& w : level.warnings) named = named || w.find("disagree") != std::string::npos;
  EXPECT_TRUE(named);
  // The combined direction is off by some of the 4 degrees; the error bar
  // covers it.
  const double tilt = AngleDeg(level.up_model, f.up_model);
  EXPECT_LT(tilt, 2.0 * level.tilt_sigma_deg) << level.tilt_sigma_deg;
  const Json j = JsonFromLevelingReport(level);
  EXPECT_TRUE(j["gravity"]["disagree"].get<bool>());
  EXPECT_TRUE(j["gravity"]["flight_plane"]["used"].get<bool>());
  EXPECT_GT(j["tilt_sigma_deg"].get<double>(), 0.0);
}

TEST(Gravity, LevelUpNamesAndOptions) {
  EXPECT_EQ(LevelUpFromName("auto"), LevelUp::kAuto);
  EXPECT_EQ(LevelUpFromName(LevelUpName(LevelUp::kGroundNormal)), LevelUp::kGroundNormal);
  EXPECT_THROW(LevelUpFromName("up"), std::invalid_argument);
  GravityOptions o;
  std::string error;
  EXPECT_TRUE(o.IsValid(&error)) << error;
  o.max_gps_sigma_deg = 0;
  EXPECT_FALSE(o.IsValid(&error));
}

}  // namespace
}  // namespace geoalign
