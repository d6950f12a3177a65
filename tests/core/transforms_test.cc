#include "core/transforms.h"

#include <cmath>

#include <gtest/gtest.h>

namespace geoalign {
namespace {

constexpr double kPi = 3.14159265358979323846;

TEST(Rigid3, ComposeAndInverseRoundTrip) {
  const Rigid3 b_from_a(
      Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized())),
      Eigen::Vector3d(1, -2, 0.5));
  const Rigid3 c_from_b(Eigen::Quaterniond(Eigen::AngleAxisd(-1.1, Eigen::Vector3d::UnitZ())),
                        Eigen::Vector3d(10, 0, -3));
  const Eigen::Vector3d x_a(0.7, -0.2, 4.0);
  const Rigid3 c_from_a = c_from_b * b_from_a;
  EXPECT_LT((c_from_a * x_a - c_from_b * (b_from_a * x_a)).norm(), 1e-12);
  EXPECT_LT((c_from_a.Inverse() * (c_from_a * x_a) - x_a).norm(), 1e-12);
  const Rigid3 back = Rigid3::FromMatrix(c_from_a.ToMatrix3x4());
  EXPECT_LT((back * x_a - c_from_a * x_a).norm(), 1e-12);
}

TEST(Rigid3, QuarterTurnAboutZMapsXToY) {
  const Rigid3 t(Eigen::Quaterniond(Eigen::AngleAxisd(kPi / 2, Eigen::Vector3d::UnitZ())),
                 Eigen::Vector3d(0, 0, 1));
  const Eigen::Vector3d y = t * Eigen::Vector3d(1, 0, 0);
  EXPECT_NEAR(y.x(), 0.0, 1e-15);
  EXPECT_NEAR(y.y(), 1.0, 1e-15);
  EXPECT_NEAR(y.z(), 1.0, 1e-15);
}

TEST(Rigid3, FromMatrixRejectsNonRotation) {
  Eigen::Matrix<double, 3, 4> m = Eigen::Matrix<double, 3, 4>::Zero();
  m(0, 0) = 2;
  m(1, 1) = 1;
  m(2, 2) = 1;
  EXPECT_THROW(Rigid3::FromMatrix(m), std::invalid_argument);
}

TEST(Sim3, LiteralValueAndRoundTrip) {
  // s = 2, 90 degrees about Z, t = (1, 2, 3): (1, 0, 0) -> (1, 4, 3).
  const Sim3 t(2.0, Eigen::Quaterniond(Eigen::AngleAxisd(kPi / 2, Eigen::Vector3d::UnitZ())),
               Eigen::Vector3d(1, 2, 3));
  const Eigen::Vector3d y = t * Eigen::Vector3d(1, 0, 0);
  EXPECT_NEAR(y.x(), 1.0, 1e-14);
  EXPECT_NEAR(y.y(), 4.0, 1e-14);
  EXPECT_NEAR(y.z(), 3.0, 1e-14);
  const Eigen::Vector3d x(0.3, -7, 2);
  EXPECT_LT((t.Inverse() * (t * x) - x).norm(), 1e-12);
  EXPECT_LT(((t * t.Inverse()) * x - x).norm(), 1e-12);
  const Sim3 back = Sim3::FromMatrix(t.ToMatrix3x4());
  EXPECT_NEAR(back.scale, 2.0, 1e-14);
  EXPECT_LT((back * x - t * x).norm(), 1e-12);
}

TEST(Sim3, TinyAndHalfTurnRotationsSurviveMatrixRoundTrip) {
  for (double angle : {1e-24, 1e-12, kPi - 1e-9, kPi}) {
    const Sim3 t(
        0.5, Eigen::Quaterniond(Eigen::AngleAxisd(angle, Eigen::Vector3d(0, 1, 1).normalized())),
        Eigen::Vector3d(1, 1, 1));
    const Sim3 back = Sim3::FromMatrix(t.ToMatrix3x4());
    EXPECT_NEAR(back.scale, 0.5, 1e-14) << angle;
    EXPECT_NEAR(back.rotation.angularDistance(t.rotation), 0.0, 1e-9) << angle;
  }
}

TEST(Sim2, ComposeInverseAndMatrix) {
  const Sim2 b_from_a(3.0, 0.25, Eigen::Vector2d(4, -1));
  const Sim2 c_from_b(0.5, -1.0, Eigen::Vector2d(0, 2));
  const Eigen::Vector2d x(1.5, 2.5);
  EXPECT_LT(((c_from_b * b_from_a) * x - c_from_b * (b_from_a * x)).norm(), 1e-12);
  EXPECT_LT((b_from_a.Inverse() * (b_from_a * x) - x).norm(), 1e-12);
  const Sim2 back = Sim2::FromMatrix(b_from_a.ToMatrix2x3());
  EXPECT_NEAR(back.scale, 3.0, 1e-14);
  EXPECT_NEAR(back.angle_rad, 0.25, 1e-14);
  // s = 2, 90 degrees: (1, 0) -> (0, 2) + t.
  const Sim2 q(2.0, kPi / 2, Eigen::Vector2d(10, 20));
  const Eigen::Vector2d y = q * Eigen::Vector2d(1, 0);
  EXPECT_NEAR(y.x(), 10.0, 1e-14);
  EXPECT_NEAR(y.y(), 22.0, 1e-14);
}

TEST(Sim2, FromMatrixRejectsShear) {
  Eigen::Matrix<double, 2, 3> m;
  m << 1, 0.3, 0, 0, 1, 0;
  EXPECT_THROW(Sim2::FromMatrix(m), std::invalid_argument);
}

TEST(Angles, Wrapping) {
  EXPECT_NEAR(WrapAngleRad(3 * kPi), kPi, 1e-12);
  EXPECT_NEAR(WrapAngleRad(-kPi), kPi, 1e-12);
  EXPECT_NEAR(WrapAngleRad(0.5 - 4 * kPi), 0.5, 1e-12);
  EXPECT_DOUBLE_EQ(WrapDegrees360(-90), 270);
  EXPECT_DOUBLE_EQ(WrapDegrees360(720), 0);
  EXPECT_DOUBLE_EQ(WrapDegrees360(359.5), 359.5);
  EXPECT_DOUBLE_EQ(WrapDegrees180(190), -170);
  EXPECT_DOUBLE_EQ(WrapDegrees180(-190), 170);
  EXPECT_DOUBLE_EQ(WrapDegrees180(180), -180);
  EXPECT_DOUBLE_EQ(WrapDegrees180(-45), -45);
}

}  // namespace
}  // namespace geoalign
