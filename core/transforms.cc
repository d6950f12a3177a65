#include "core/transforms.h"

#include <cmath>
#include <stdexcept>

namespace geoalign {
namespace {

constexpr double kPi = 3.14159265358979323846;

void CheckRotation(const Eigen::Matrix3d& r, const char* what) {
  const double ortho = (r.transpose() * r - Eigen::Matrix3d::Identity()).norm();
  if (!(ortho < 1e-6) || !(r.determinant() > 0)) {
    throw std::invalid_argument(std::string(what) + ": 3x3 block is not a rotation");
  }
}

}  // namespace

Rigid3 Rigid3::operator*(const Rigid3& b_from_a) const {
  return Rigid3(rotation * b_from_a.rotation, rotation * b_from_a.translation + translation);
}

Rigid3 Rigid3::Inverse() const {
  const Eigen::Quaterniond r_inv = rotation.conjugate();
  return Rigid3(r_inv, -(r_inv * translation));
}

Eigen::Matrix<double, 3, 4> Rigid3::ToMatrix3x4() const {
  Eigen::Matrix<double, 3, 4> m;
  m.leftCols<3>() = rotation.toRotationMatrix();
  m.col(3) = translation;
  return m;
}

Eigen::Matrix4d Rigid3::ToMatrix4() const {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topRows<3>() = ToMatrix3x4();
  return m;
}

Rigid3 Rigid3::FromMatrix(const Eigen::Matrix<double, 3, 4>& m) {
  const Eigen::Matrix3d r = m.leftCols<3>();
  CheckRotation(r, "Rigid3::FromMatrix");
  return Rigid3(Eigen::Quaterniond(r), m.col(3));
}

Sim3 Sim3::operator*(const Sim3& b_from_a) const {
  return Sim3(scale * b_from_a.scale, rotation * b_from_a.rotation,
              scale * (rotation * b_from_a.translation) + translation);
}

Sim3 Sim3::Inverse() const {
  const Eigen::Quaterniond r_inv = rotation.conjugate();
  return Sim3(1.0 / scale, r_inv, -(r_inv * translation) / scale);
}

Eigen::Matrix<double, 3, 4> Sim3::ToMatrix3x4() const {
  Eigen::Matrix<double, 3, 4> m;
  m.leftCols<3>() = scale * rotation.toRotationMatrix();
  m.col(3) = translation;
  return m;
}

Eigen::Matrix4d Sim3::ToMatrix4() const {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topRows<3>() = ToMatrix3x4();
  return m;
}

Sim3 Sim3::FromMatrix(const Eigen::Matrix<double, 3, 4>& m) {
  const Eigen::Matrix3d sr = m.leftCols<3>();
  const double det = sr.determinant();
  if (!(det > 0) || !std::isfinite(det)) {
    throw std::invalid_argument("Sim3::FromMatrix: 3x3 block has no positive scale");
  }
  const double s = std::cbrt(det);
  const Eigen::Matrix3d r = sr / s;
  CheckRotation(r, "Sim3::FromMatrix");
  return Sim3(s, Eigen::Quaterniond(r), m.col(3));
}

Eigen::Matrix2d Sim2::LinearPart() const {
  const double c = std::cos(angle_rad), s = std::sin(angle_rad);
  Eigen::Matrix2d m;
  m << scale * c, -scale * s, scale * s, scale * c;
  return m;
}

Sim2 Sim2::operator*(const Sim2& b_from_a) const {
  return Sim2(scale * b_from_a.scale, WrapAngleRad(angle_rad + b_from_a.angle_rad),
              LinearPart() * b_from_a.translation + translation);
}

Sim2 Sim2::Inverse() const {
  const Sim2 inv_linear(1.0 / scale, WrapAngleRad(-angle_rad), Eigen::Vector2d::Zero());
  return Sim2(inv_linear.scale, inv_linear.angle_rad, -(inv_linear.LinearPart() * translation));
}

Eigen::Matrix<double, 2, 3> Sim2::ToMatrix2x3() const {
  Eigen::Matrix<double, 2, 3> m;
  m.leftCols<2>() = LinearPart();
  m.col(2) = translation;
  return m;
}

Sim2 Sim2::FromMatrix(const Eigen::Matrix<double, 2, 3>& m, double tolerance) {
  const double a = 0.5 * (m(0, 0) + m(1, 1));
  const double b = 0.5 * (m(1, 0) - m(0, 1));
  const double s = std::hypot(a, b);
  if (!(s > 0) || !std::isfinite(s)) {
    throw std::invalid_argument("Sim2::FromMatrix: zero or non-finite scale");
  }
  const double asym = std::abs(m(0, 0) - m(1, 1)) + std::abs(m(1, 0) + m(0, 1));
  if (asym > tolerance * s) {
    throw std::invalid_argument("Sim2::FromMatrix: 2x2 block is not a similarity");
  }
  return Sim2(s, std::atan2(b, a), m.col(2));
}

Sim3 Sim3FromSim2AboutZ(const Sim2& xy, double z_translation) {
  return Sim3(xy.scale,
              Eigen::Quaterniond(Eigen::AngleAxisd(xy.angle_rad, Eigen::Vector3d::UnitZ())),
              Eigen::Vector3d(xy.translation.x(), xy.translation.y(), z_translation));
}

double WrapAngleRad(double a) {
  a = std::fmod(a, 2 * kPi);
  if (a <= -kPi) a += 2 * kPi;
  if (a > kPi) a -= 2 * kPi;
  return a;
}

double WrapDegrees360(double deg) {
  double d = std::fmod(deg, 360.0);
  if (d < 0) d += 360.0;
  if (d >= 360.0) d -= 360.0;
  return d;
}

double WrapDegrees180(double deg) { return WrapDegrees360(deg + 180.0) - 180.0; }

}  // namespace geoalign
