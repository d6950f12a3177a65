#pragma once
// Frames and transforms. Name every instance after its frames:
// `cam_from_world`, `crs_from_model`, `d_from_a = d_from_c * c_from_b * b_from_a`.

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace geoalign {

// x_target = R * x_source + t.
struct Rigid3 {
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();

  Rigid3() = default;
  Rigid3(const Eigen::Quaterniond& r, const Eigen::Vector3d& t)
      : rotation(r.normalized()), translation(t) {}

  Eigen::Vector3d operator*(const Eigen::Vector3d& x) const { return rotation * x + translation; }
  // c_from_a = c_from_b * b_from_a.
  Rigid3 operator*(const Rigid3& b_from_a) const;
  Rigid3 Inverse() const;
  Eigen::Matrix<double, 3, 4> ToMatrix3x4() const;
  Eigen::Matrix4d ToMatrix4() const;
  // Throws std::invalid_argument when the 3x3 block is not a rotation (1e-6).
  static Rigid3 FromMatrix(const Eigen::Matrix<double, 3, 4>& m);
};

// x_target = s * R * x_source + t, s > 0.
struct Sim3 {
  double scale = 1.0;
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();

  Sim3() = default;
  Sim3(double s, const Eigen::Quaterniond& r, const Eigen::Vector3d& t)
      : scale(s), rotation(r.normalized()), translation(t) {}
  explicit Sim3(const Rigid3& rigid)
      : scale(1.0), rotation(rigid.rotation), translation(rigid.translation) {}

  Eigen::Vector3d operator*(const Eigen::Vector3d& x) const {
    return scale * (rotation * x) + translation;
  }
  Sim3 operator*(const Sim3& b_from_a) const;
  Sim3 Inverse() const;
  Eigen::Matrix<double, 3, 4> ToMatrix3x4() const;
  Eigen::Matrix4d ToMatrix4() const;
  // Accepts s*R with s > 0 in the 3x3 block; throws std::invalid_argument otherwise.
  static Sim3 FromMatrix(const Eigen::Matrix<double, 3, 4>& m);
};

// 2D similarity x_target = s * R(angle) * x_source + t, with R(angle) the
// rotation by `angle_rad` in the frame's own axes (counter-clockwise when the
// second axis points up; for image pixels, y down, it appears clockwise on
// screen).
struct Sim2 {
  double scale = 1.0;
  double angle_rad = 0.0;
  Eigen::Vector2d translation = Eigen::Vector2d::Zero();

  Sim2() = default;
  Sim2(double s, double a, const Eigen::Vector2d& t) : scale(s), angle_rad(a), translation(t) {}

  Eigen::Matrix2d LinearPart() const;  // s * R
  Eigen::Vector2d operator*(const Eigen::Vector2d& x) const {
    return LinearPart() * x + translation;
  }
  Sim2 operator*(const Sim2& b_from_a) const;
  Sim2 Inverse() const;
  Eigen::Matrix<double, 2, 3> ToMatrix2x3() const;
  // [[a, -b, tx], [b, a, ty]]; throws std::invalid_argument when the 2x2 block
  // is not a positive similarity within `tolerance` (relative).
  static Sim2 FromMatrix(const Eigen::Matrix<double, 2, 3>& m, double tolerance = 1e-6);
};

// The 2D similarity of the XY plane as a 3D one about +Z:
// Sim3(s, Rz(angle), (tx, ty, z_translation)), so target z = s * z + z_translation.
Sim3 Sim3FromSim2AboutZ(const Sim2& xy, double z_translation = 0.0);

// Wraps an angle to (-pi, pi].
double WrapAngleRad(double a);
// Wraps degrees to [0, 360).
double WrapDegrees360(double deg);
// Wraps degrees (an angle difference) to [-180, 180).
double WrapDegrees180(double deg);

inline double DegFromRad(double r) { return r * 57.29577951308232; }
inline double RadFromDeg(double d) { return d * 0.017453292519943295; }

}  // namespace geoalign
