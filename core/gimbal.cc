#include "core/gimbal.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Geometry>

#include "core/transforms.h"

namespace geoalign {
namespace {

// ENU from NED (and back: the same swap): east = NED y, north = NED x, up = -NED z.
Eigen::Matrix3d EnuFromNed() {
  Eigen::Matrix3d m;
  m << 0, 1, 0, 1, 0, 0, 0, 0, -1;
  return m;
}

// The gimbal's axes (x forward, y right, z down) of the camera's (x right,
// y down, z forward): columns are camera x, y, z in gimbal coordinates.
Eigen::Matrix3d GimbalFromCamera() {
  Eigen::Matrix3d m;
  m << 0, 0, 1, 1, 0, 0, 0, 1, 0;
  return m;
}

Eigen::Matrix3d NedFromGimbal(const GimbalAngles& a) {
  using Eigen::AngleAxisd;
  return (AngleAxisd(RadFromDeg(a.yaw_deg), Eigen::Vector3d::UnitZ()) *
          AngleAxisd(RadFromDeg(a.roll_deg), Eigen::Vector3d::UnitX()) *
          AngleAxisd(RadFromDeg(a.pitch_deg), Eigen::Vector3d::UnitY()))
      .toRotationMatrix();
}

}  // namespace

Eigen::Matrix3d EnuFromCamera(const GimbalAngles& angles) {
  return EnuFromNed() * NedFromGimbal(angles) * GimbalFromCamera();
}

GimbalAngles GimbalAnglesFromEnuFromCamera(const Eigen::Matrix3d& enu_from_camera) {
  // R = Rz(y) Rx(r) Ry(p) has third row (-cos r sin p, sin r, cos r cos p)
  // and second column (-sin y cos r, cos y cos r, sin r).
  const Eigen::Matrix3d r = EnuFromNed() * enu_from_camera * GimbalFromCamera().transpose();
  GimbalAngles a;
  a.roll_deg = DegFromRad(std::asin(std::clamp(r(2, 1), -1.0, 1.0)));
  if (std::hypot(r(2, 0), r(2, 2)) > 1e-9) {
    a.pitch_deg = DegFromRad(std::atan2(-r(2, 0), r(2, 2)));
    a.yaw_deg = DegFromRad(std::atan2(-r(0, 1), r(1, 1)));
  } else {  // the right axis vertical: take pitch 0, the optical axis's heading
    a.pitch_deg = 0.0;
    a.yaw_deg = DegFromRad(std::atan2(r(1, 0), r(0, 0)));
  }
  if (a.yaw_deg <= -180.0) a.yaw_deg += 360.0;
  if (a.pitch_deg <= -180.0) a.pitch_deg += 360.0;
  return a;
}

Eigen::Vector3d DownInCamera(const GimbalAngles& angles) {
  GimbalAngles level = angles;
  level.yaw_deg = 0.0;
  return EnuFromCamera(level).transpose() * Eigen::Vector3d(0, 0, -1);
}

}  // namespace geoalign
