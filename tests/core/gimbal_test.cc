// DJI gimbal angles <-> the camera's attitude in ENU: round trips near and
// away from nadir, where a nadir photo's image top points, the sideways
// tilt near nadir written as a small roll (never the Z-Y-X gimbal-lock
// split), and gravity in the camera.
#include "core/gimbal.h"

#include <cmath>
#include <random>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "core/transforms.h"

namespace geoalign {
namespace {

double AngleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return DegFromRad(std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)));
}

// Compass bearing of a horizontal-ish ENU direction.
double BearingDeg(const Eigen::Vector3d& enu) {
  return WrapDegrees360(DegFromRad(std::atan2(enu.x(), enu.y())));
}

double YawDifferenceDeg(double a, double b) { return std::abs(std::remainder(a - b, 360.0)); }

// A camera looking straight down with its image top at compass `heading_deg`.
Eigen::Matrix3d NadirEnuFromCamera(double heading_deg) {
  const double h = RadFromDeg(heading_deg);
  const Eigen::Vector3d top(std::sin(h), std::cos(h), 0.0);
  Eigen::Matrix3d enu_from_camera;
  enu_from_camera.col(1) = -top;                       // image down
  enu_from_camera.col(2) = Eigen::Vector3d(0, 0, -1);  // optical axis
  enu_from_camera.col(0) = enu_from_camera.col(1).cross(enu_from_camera.col(2));
  return enu_from_camera;
}

TEST(Gimbal, RoundTripsNearAndAwayFromNadir) {
  for (const double yaw : {0.0, 45.0, 358.0, -140.0}) {
    for (const double pitch : {-90.0, -89.9, -60.0, -30.0, 0.0}) {
      for (const double roll : {0.0, 0.3, -2.0}) {
        const GimbalAngles in{yaw, pitch, roll};
        const Eigen::Matrix3d enu_from_camera = EnuFromCamera(in);
        ASSERT_TRUE((enu_from_camera.transpose() * enu_from_camera)
                        .isApprox(Eigen::Matrix3d::Identity(), 1e-12));
        ASSERT_NEAR(enu_from_camera.determinant(), 1.0, 1e-12);
        const GimbalAngles out = GimbalAnglesFromEnuFromCamera(enu_from_camera);
        EXPECT_LT(YawDifferenceDeg(out.yaw_deg, yaw), 1e-9) << yaw << " " << pitch << " " << roll;
        EXPECT_NEAR(out.pitch_deg, pitch, 1e-9) << yaw << " " << pitch << " " << roll;
        EXPECT_NEAR(out.roll_deg, roll, 1e-9) << yaw << " " << pitch << " " << roll;
        EXPECT_GT(out.yaw_deg, -180.0);
        EXPECT_LE(out.yaw_deg, 180.0);
        EXPECT_TRUE(EnuFromCamera(out).isApprox(enu_from_camera, 1e-12));
      }
    }
  }
  // Any attitude a gimbal takes comes back as the same rotation.
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> yaw(-180, 180), pitch(-120, 30), roll(-45, 45);
  for (int i = 0; i < 200; ++i) {
    const GimbalAngles in{yaw(rng), pitch(rng), roll(rng)};
    const Eigen::Matrix3d enu_from_camera = EnuFromCamera(in);
    EXPECT_TRUE(EnuFromCamera(GimbalAnglesFromEnuFromCamera(enu_from_camera))
                    .isApprox(enu_from_camera, 1e-12));
  }
}

TEST(Gimbal, NadirImageTopPointsAtTheYaw) {
  // The Brighton photos' values (DJI_0018: yaw +45.00, pitch -89.90, roll
  // +0.00): the optical axis 0.1 degree from straight down, leaning towards
  // the heading, and the image top (camera -y) at the heading.
  const Eigen::Matrix3d brighton = EnuFromCamera({45.0, -89.9, 0.0});
  EXPECT_NEAR(AngleDeg(brighton.col(2), Eigen::Vector3d(0, 0, -1)), 0.1, 1e-9);
  EXPECT_NEAR(BearingDeg(brighton.col(2)), 45.0, 1e-6);
  EXPECT_NEAR(BearingDeg(-brighton.col(1)), 45.0, 1e-6);
  EXPECT_NEAR(brighton.col(0).z(), 0.0, 1e-12);  // roll 0: the image's x axis level
  for (const double heading : {0.0, 45.0, 358.0, -132.0}) {
    const Eigen::Matrix3d nadir = EnuFromCamera({heading, -90.0, 0.0});
    EXPECT_TRUE(nadir.isApprox(NadirEnuFromCamera(heading), 1e-12)) << heading;
  }
  // Pitch 0: looking along the heading with the image's down down.
  const Eigen::Matrix3d level = EnuFromCamera({90.0, 0.0, 0.0});
  EXPECT_TRUE(level.col(2).isApprox(Eigen::Vector3d(1, 0, 0), 1e-12));
  EXPECT_TRUE(level.col(1).isApprox(Eigen::Vector3d(0, 0, -1), 1e-12));
  // Pitch -60 at yaw 0: 30 degrees below the horizon, towards north.
  const Eigen::Matrix3d oblique = EnuFromCamera({0.0, -60.0, 0.0});
  EXPECT_TRUE(oblique.col(2).isApprox(Eigen::Vector3d(0, 0.5, -std::sqrt(0.75)), 1e-12));
}

TEST(Gimbal, NearNadirTheHeadingIsTheYawAndTheRollStaysSmall) {
  // A camera looking down with its image top at 358 degrees, leaning 0.3
  // degrees sideways (about the heading axis) and 0.2 forward: what synth
  // makes. The Z-Y-X split would give yaw ~88 and roll ~-90 here.
  for (const double heading : {358.0, 45.0, 180.0}) {
    for (const double side : {0.3, -0.3, 0.0}) {
      const Eigen::Vector3d forward(std::sin(RadFromDeg(heading)), std::cos(RadFromDeg(heading)),
                                    0.0);
      const Eigen::Matrix3d lean =
          (Eigen::AngleAxisd(RadFromDeg(side), forward) *
           Eigen::AngleAxisd(RadFromDeg(0.2), forward.cross(Eigen::Vector3d::UnitZ())))
              .toRotationMatrix();
      const Eigen::Matrix3d enu_from_camera = lean * NadirEnuFromCamera(heading);
      const GimbalAngles a = GimbalAnglesFromEnuFromCamera(enu_from_camera);
      EXPECT_LT(YawDifferenceDeg(a.yaw_deg, heading), 0.01) << heading << " " << side;
      EXPECT_NEAR(a.roll_deg, side, 0.01) << heading << " " << side;
      EXPECT_NEAR(a.pitch_deg, -90.0 + 0.2, 0.01) << heading << " " << side;
      EXPECT_TRUE(EnuFromCamera(a).isApprox(enu_from_camera, 1e-12));
      // Positive roll: the camera's right side down, the optical axis leaning left.
      const Eigen::Vector3d right = NadirEnuFromCamera(heading).col(0);
      if (side != 0.0) {
        EXPECT_EQ(enu_from_camera.col(2).dot(right) < 0, side > 0);
      }
    }
  }
}

TEST(Gimbal, DownInCameraIsGravityWhateverTheYaw) {
  EXPECT_LT((DownInCamera({0, -90, 0}) - Eigen::Vector3d(0, 0, 1)).norm(), 1e-12);  // nadir
  EXPECT_LT((DownInCamera({0, 0, 0}) - Eigen::Vector3d(0, 1, 0)).norm(), 1e-12);    // horizon
  // Horizontal, right side down: gravity towards the image's right.
  EXPECT_LT((DownInCamera({0, 0, 90}) - Eigen::Vector3d(1, 0, 0)).norm(), 1e-12);
  // Nadir, right side down: the optical axis leans left, so down is to the
  // camera's right of it.
  EXPECT_GT(DownInCamera({0, -90, 5}).x(), 0.08);
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> yaw(-180, 180), pitch(-90, 30), roll(-30, 30);
  for (int i = 0; i < 50; ++i) {
    const GimbalAngles a{yaw(rng), pitch(rng), roll(rng)};
    const Eigen::Vector3d down = EnuFromCamera(a).transpose() * Eigen::Vector3d(0, 0, -1);
    EXPECT_LT((DownInCamera(a) - down).norm(), 1e-12);
    // With roll 0 the order does not matter: the aerospace Z-Y-X formula.
    const double p = RadFromDeg(a.pitch_deg);
    EXPECT_LT(
        (DownInCamera({a.yaw_deg, a.pitch_deg, 0}) - Eigen::Vector3d(0, std::cos(p), -std::sin(p)))
            .norm(),
        1e-12);
  }
}

}  // namespace
}  // namespace geoalign
