// Ground plane: known planes with outliers, walls and roofs; the levelling
// transform against literal values.
#include "reconstruct/ground_plane.h"

#include <random>

#include <gtest/gtest.h>

namespace geoalign {
namespace {

double AngleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return DegFromRad(std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)));
}

struct Scene {
  std::vector<Eigen::Vector3d> points, centers, axes;
  Eigen::Vector3d normal;  // true ground normal (up)
};

// A ground plane tilted by `tilt_deg`, `n_ground` points with noise, uniform
// outliers, cameras at `height` above it looking down; everything in the
// frame `world_from_local` with scale `scale`.
Scene MakeScene(int n_ground, int n_outliers, double tilt_deg, double scale, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-50, 50);
  std::normal_distribution<double> noise(0, 0.1);
  const Eigen::Quaterniond world_r_local(
      Eigen::AngleAxisd(RadFromDeg(tilt_deg), Eigen::Vector3d(1, 0.5, 0).normalized()));
  const Eigen::Vector3d offset(300, -20, 7);
  auto to_world = [&](const Eigen::Vector3d& local) -> Eigen::Vector3d {
    return scale * (world_r_local * local) + offset;
  };
  Scene s;
  s.normal = world_r_local * Eigen::Vector3d::UnitZ();
  for (int i = 0; i < n_ground; ++i) s.points.push_back(to_world({u(rng), u(rng), noise(rng)}));
  std::uniform_real_distribution<double> uz(-20, 40);
  for (int i = 0; i < n_outliers; ++i) s.points.push_back(to_world({u(rng), u(rng), uz(rng)}));
  for (int i = 0; i < 12; ++i) {
    s.centers.push_back(to_world({-40.0 + 8 * i, (i % 3 - 1) * 20.0, 40.0 + noise(rng)}));
    s.axes.push_back(world_r_local * Eigen::Vector3d(0.05 * (i % 3 - 1), 0.02, -1).normalized());
  }
  // Return the transform through the points only.
  return s;
}

void AddWall(Scene* s, int n, double scale, uint64_t seed) {
  // A vertical wall x = 30 (local), 0..25 high, inside the flown area.
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-50, 50), h(0, 25);
  const Eigen::Vector3d up = s->normal;
  const Eigen::Vector3d across = up.unitOrthogonal();
  const Eigen::Vector3d along = up.cross(across);
  const Eigen::Vector3d base = s->points[0];  // on the ground
  for (int i = 0; i < n; ++i) {
    s->points.push_back(base + scale * (30.0 * across + u(rng) * along + h(rng) * up));
  }
}

TEST(GroundPlane, FindsATiltedGroundAmongOutliers) {
  for (double scale : {0.001, 1.0, 1000.0}) {  // SfM units are arbitrary
    Scene s = MakeScene(3000, 1500, 25.0, scale, 7);
    const GroundPlaneReport r = FitGroundPlane(s.points, s.centers, s.axes);
    ASSERT_TRUE(r.success) << r.reason;
    EXPECT_LT(AngleDeg(r.plane.head<3>(), s.normal), 0.5) << "scale " << scale;
    EXPECT_GE(r.num_inliers, 2900);
    EXPECT_LT(r.num_inliers, 3300);
    // Threshold in the scene's units.
    EXPECT_GT(r.threshold, 0.1 * scale);
    EXPECT_LT(r.threshold, 3.0 * scale);
    // Levelled: normal is +Z, ground at z = 0, cameras above.
    const Sim3& l = r.leveled_from_model;
    EXPECT_LT(AngleDeg(l.rotation * s.normal, Eigen::Vector3d::UnitZ()), 0.5);
    EXPECT_NEAR((l * s.points[0]).z(), 0.0, 0.5 * scale);
    for (const auto& c : s.centers) EXPECT_NEAR((l * c).z(), 40.0 * scale, 2.0 * scale);
  }
}

TEST(GroundPlane, RejectsAWallLargerThanTheGround) {
  Scene s = MakeScene(2000, 300, 10.0, 1.0, 11);
  AddWall(&s, 3000, 1.0, 12);  // more wall points than ground points
  const GroundPlaneReport r = FitGroundPlane(s.points, s.centers, s.axes);
  ASSERT_TRUE(r.success) << r.reason;
  EXPECT_LT(AngleDeg(r.plane.head<3>(), s.normal), 0.5);
  ASSERT_GE(r.candidates.size(), 2u);
  EXPECT_FALSE(r.candidates[0].accepted);  // the wall came first and was rejected
  EXPECT_FALSE(r.candidates[0].reason.empty());
  EXPECT_GT(std::abs(r.candidates[0].plane.head<3>().dot(s.normal)), -1.0);
  EXPECT_LT(std::abs(r.candidates[0].plane.head<3>().dot(s.normal)), 0.1);  // vertical
  EXPECT_TRUE(r.candidates.back().accepted);
}

TEST(GroundPlane, RejectsARoofLargerThanTheGround) {
  Scene s = MakeScene(2000, 200, 5.0, 1.0, 21);
  // A flat roof 12 m up over a large part of the area, with more points than
  // the ground.
  std::mt19937_64 rng(22);
  std::uniform_real_distribution<double> u(-45, 45);
  const Eigen::Vector3d up = s.normal, a = up.unitOrthogonal(), b = up.cross(a);
  const Eigen::Vector3d ground_pt = s.points[0];
  for (int i = 0; i < 2600; ++i)
    s.points.push_back(ground_pt + 12.0 * up + u(rng) * a + u(rng) * b);
  const GroundPlaneReport r = FitGroundPlane(s.points, s.centers, s.axes);
  ASSERT_TRUE(r.success) << r.reason;
  ASSERT_GE(r.candidates.size(), 2u);
  EXPECT_NE(r.candidates[0].reason.find("roof"), std::string::npos) << r.candidates[0].reason;
  // The ground, not the roof: the cameras are 40 above it, not 28.
  const Sim3& l = r.leveled_from_model;
  double mean_h = 0;
  for (const auto& c : s.centers) mean_h += (l * c).z() / s.centers.size();
  EXPECT_NEAR(mean_h, 40.0, 1.0);
}

TEST(GroundPlane, NormalPointsTowardsTheCamerasWhateverTheSfmOrientation) {
  // COLMAP models are often upside down: cameras at negative z.
  Scene s = MakeScene(2000, 100, 180.0, 1.0, 31);
  const GroundPlaneReport r = FitGroundPlane(s.points, s.centers, s.axes);
  ASSERT_TRUE(r.success) << r.reason;
  EXPECT_LT(AngleDeg(r.plane.head<3>(), s.normal), 0.5);
  for (const auto& c : s.centers) EXPECT_GT((r.leveled_from_model * c).z(), 30.0);
}

TEST(GroundPlane, FailsWithAReasonWhenNothingQualifies) {
  // Only a wall, cameras looking at the ground that is not there.
  Scene s = MakeScene(0, 0, 0.0, 1.0, 41);
  s.points.push_back(Eigen::Vector3d::Zero());
  AddWall(&s, 2000, 1.0, 42);
  s.points.erase(s.points.begin());
  const GroundPlaneReport r = FitGroundPlane(s.points, s.centers, s.axes);
  EXPECT_FALSE(r.success);
  EXPECT_FALSE(r.reason.empty());
  EXPECT_FALSE(FitGroundPlane({}, s.centers, s.axes).success);
}

TEST(GroundPlane, LeveledFromPlaneLiterals) {
  // z = 5 plane, normal up: a pure translation by -5 in z, and the origin's
  // projection (1, 2, 5) to (0, 0, 0).
  const Sim3 a = LeveledFromPlane(Eigen::Vector4d(0, 0, 1, -5), Eigen::Vector3d(1, 2, 9));
  EXPECT_LT((a * Eigen::Vector3d(1, 2, 5)).norm(), 1e-12);
  EXPECT_LT((a * Eigen::Vector3d(4, 2, 8) - Eigen::Vector3d(3, 0, 3)).norm(), 1e-12);
  EXPECT_DOUBLE_EQ(a.scale, 1.0);
  // Normal -Y (the plane y = 3 seen from y < 3): -Y goes to +Z.
  const Sim3 b = LeveledFromPlane(Eigen::Vector4d(0, -1, 0, 3), Eigen::Vector3d(0, 3, 0));
  EXPECT_LT((b.rotation * Eigen::Vector3d(0, -1, 0) - Eigen::Vector3d::UnitZ()).norm(), 1e-12);
  EXPECT_NEAR((b * Eigen::Vector3d(7, 1, -2)).z(), 2.0, 1e-12);
  // Least squares on an exact plane.
  std::vector<Eigen::Vector3d> pts = {{0, 0, 1}, {1, 0, 1}, {0, 1, 1}, {1, 1, 1}};
  auto p = FitPlaneLeastSquares(pts);
  ASSERT_TRUE(p);
  EXPECT_NEAR(std::abs((*p)[2]), 1.0, 1e-12);
  EXPECT_NEAR((*p)[3] / (*p)[2], -1.0, 1e-12);
  EXPECT_FALSE(FitPlaneLeastSquares({{0, 0, 0}, {1, 1, 1}, {2, 2, 2}}));
}

TEST(GroundPlane, OptionsValidate) {
  GroundPlaneOptions o;
  std::string e;
  EXPECT_TRUE(o.IsValid(&e));
  o.threshold_fraction = 0;
  EXPECT_FALSE(o.IsValid(&e));
  EXPECT_NE(e.find("threshold_fraction"), std::string::npos);
}

}  // namespace
}  // namespace geoalign
