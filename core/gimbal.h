#pragma once
// A camera's attitude from DJI gimbal angles (XMP drone-dji:GimbalYawDegree,
// GimbalPitchDegree, GimbalRollDegree) and back: the one conversion synth/
// writes, reconstruct/'s gravity cue and locate/'s stabilised view read.
//
// DJI's angles, in the local north-east-down frame DJI documents:
//   yaw    the heading of the gimbal's forward axis, degrees clockwise from
//          true north;
//   pitch  0 = the optical axis horizontal, -90 = straight down;
//   roll   right-handed about the forward axis: positive = the camera's right
//          side down (at pitch 0 the horizon's right end rises in the photo).
// Gimbal frame: x forward (the optical axis), y right, z down (the image's
// down). The angles are applied in the gimbal's mechanical order, yaw
// (outermost), roll, pitch (the camera's own axis):
//   ned_from_gimbal = Rz(yaw) * Rx(roll) * Ry(pitch).
// With roll 0 this is the same rotation as the aerospace Z-Y-X order, and at
// pitch 0 roll turns the image about the optical axis in both; near nadir
// (where Z-Y-X is in gimbal lock) roll is a sideways tilt of the optical axis
// (positive: towards the image's left) and yaw stays the heading, which is
// how a DJI gimbal reports a mapping photo (roll +0.00, yaw = the heading,
// pitch -89.9..-90) and how OpenDroneMap reads it. A nadir photo's image top
// points along yaw.
//
// The camera frame is COLMAP's / OpenCV's: x right, y down, z forward along
// the optical axis (camera x = gimbal y, y = gimbal z, z = gimbal x). ENU is
// local east-north-up with true north.

#include <Eigen/Core>

namespace geoalign {

struct GimbalAngles {
  double yaw_deg = 0.0;
  double pitch_deg = -90.0;
  double roll_deg = 0.0;
};

// The camera's axes (columns: camera x, y, z) in ENU for DJI gimbal angles.
Eigen::Matrix3d EnuFromCamera(const GimbalAngles& angles);

// The inverse, in DJI's ranges: yaw in (-180, 180], pitch in (-180, 180]
// (-90 straight down), roll in [-90, 90]. Near nadir the roll stays small and
// the yaw is the heading of the image top; a camera whose right axis is
// vertical (roll +-90, where this order locks) gets pitch 0 and the yaw of its
// optical axis. `enu_from_camera` must be a rotation.
GimbalAngles GimbalAnglesFromEnuFromCamera(const Eigen::Matrix3d& enu_from_camera);

// Gravity (the unit down vector) in camera coordinates: it does not depend
// on the yaw.
Eigen::Vector3d DownInCamera(const GimbalAngles& angles);

}  // namespace geoalign
