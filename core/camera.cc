#include "core/camera.h"

#include <cmath>
#include <limits>
#include <stdexcept>

#include <Eigen/LU>

namespace geoalign {

int CameraModelNumParams(CameraModelId model) {
  switch (model) {
    case CameraModelId::kSimplePinhole:
      return 3;
    case CameraModelId::kPinhole:
      return 4;
    case CameraModelId::kSimpleRadial:
      return 4;
    case CameraModelId::kRadial:
      return 5;
    case CameraModelId::kOpenCV:
      return 8;
  }
  throw std::invalid_argument("unknown camera model");
}

std::string CameraModelName(CameraModelId model) {
  switch (model) {
    case CameraModelId::kSimplePinhole:
      return "SIMPLE_PINHOLE";
    case CameraModelId::kPinhole:
      return "PINHOLE";
    case CameraModelId::kSimpleRadial:
      return "SIMPLE_RADIAL";
    case CameraModelId::kRadial:
      return "RADIAL";
    case CameraModelId::kOpenCV:
      return "OPENCV";
  }
  throw std::invalid_argument("unknown camera model");
}

CameraModelId CameraModelFromName(const std::string& name) {
  for (int id = 0; id <= 4; ++id) {
    if (CameraModelName(static_cast<CameraModelId>(id)) == name) {
      return static_cast<CameraModelId>(id);
    }
  }
  throw std::invalid_argument("unsupported camera model '" + name +
                              "' (SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL, OPENCV)");
}

CameraModelId CameraModelFromId(int id) {
  if (id < 0 || id > 4) {
    throw std::invalid_argument("unsupported camera model id " + std::to_string(id));
  }
  return static_cast<CameraModelId>(id);
}

namespace {
bool SingleFocal(CameraModelId m) {
  return m == CameraModelId::kSimplePinhole || m == CameraModelId::kSimpleRadial ||
         m == CameraModelId::kRadial;
}
}  // namespace

double Camera::FocalX() const { return params.at(0); }
double Camera::FocalY() const { return SingleFocal(model) ? params.at(0) : params.at(1); }
double Camera::PrincipalX() const { return SingleFocal(model) ? params.at(1) : params.at(2); }
double Camera::PrincipalY() const { return SingleFocal(model) ? params.at(2) : params.at(3); }

bool Camera::IsValid(std::string* error) const {
  if (static_cast<int>(params.size()) != CameraModelNumParams(model)) {
    *error = CameraModelName(model) + " needs " + std::to_string(CameraModelNumParams(model)) +
             " parameters, got " + std::to_string(params.size());
    return false;
  }
  if (width <= 0 || height <= 0) return *error = "camera size must be positive", false;
  for (double p : params) {
    if (!std::isfinite(p)) return *error = "camera parameter is not finite", false;
  }
  if (!(FocalX() > 0) || !(FocalY() > 0)) return *error = "focal length must be > 0", false;
  return true;
}

Eigen::Vector2d Distort(const Camera& camera, const Eigen::Vector2d& uv) {
  const double u = uv.x(), v = uv.y();
  const double u2 = u * u, v2 = v * v, uv_ = u * v, r2 = u2 + v2;
  const auto& p = camera.params;
  switch (camera.model) {
    case CameraModelId::kSimplePinhole:
    case CameraModelId::kPinhole:
      return uv;
    case CameraModelId::kSimpleRadial: {
      const double radial = p[3] * r2;
      return uv + uv * radial;
    }
    case CameraModelId::kRadial: {
      const double radial = p[3] * r2 + p[4] * r2 * r2;
      return uv + uv * radial;
    }
    case CameraModelId::kOpenCV: {
      const double k1 = p[4], k2 = p[5], p1 = p[6], p2 = p[7];
      const double radial = k1 * r2 + k2 * r2 * r2;
      const double du = u * radial + 2 * p1 * uv_ + p2 * (r2 + 2 * u2);
      const double dv = v * radial + 2 * p2 * uv_ + p1 * (r2 + 2 * v2);
      return Eigen::Vector2d(u + du, v + dv);
    }
  }
  throw std::invalid_argument("unknown camera model");
}

Eigen::Vector2d Undistort(const Camera& camera, const Eigen::Vector2d& distorted) {
  if (camera.model == CameraModelId::kSimplePinhole || camera.model == CameraModelId::kPinhole) {
    return distorted;
  }
  // Newton's method on f(x) = Distort(x) - distorted, numerical Jacobian.
  Eigen::Vector2d x = distorted;
  constexpr double kEps = 1e-10;  // relative step, as COLMAP
  for (int iter = 0; iter < 100; ++iter) {
    const Eigen::Vector2d f = Distort(camera, x) - distorted;
    if (f.squaredNorm() < 1e-30) break;
    Eigen::Matrix2d jac;
    for (int d = 0; d < 2; ++d) {
      const double step = std::max(kEps, std::abs(x[d]) * kEps) * 1e3;
      Eigen::Vector2d xp = x, xm = x;
      xp[d] += step;
      xm[d] -= step;
      jac.col(d) = (Distort(camera, xp) - Distort(camera, xm)) / (2 * step);
    }
    const Eigen::Vector2d dx = jac.partialPivLu().solve(f);
    x -= dx;
    if (!x.allFinite()) break;
    if (dx.squaredNorm() < 1e-30) break;
  }
  return x;
}

Eigen::Vector2d ImgFromCam(const Camera& camera, const Eigen::Vector3d& p) {
  if (!(p.z() > 0)) {
    return Eigen::Vector2d::Constant(std::numeric_limits<double>::quiet_NaN());
  }
  const Eigen::Vector2d d = Distort(camera, Eigen::Vector2d(p.x() / p.z(), p.y() / p.z()));
  return Eigen::Vector2d(camera.FocalX() * d.x() + camera.PrincipalX(),
                         camera.FocalY() * d.y() + camera.PrincipalY());
}

Eigen::Vector3d CamFromImg(const Camera& camera, const Eigen::Vector2d& xy) {
  const Eigen::Vector2d d((xy.x() - camera.PrincipalX()) / camera.FocalX(),
                          (xy.y() - camera.PrincipalY()) / camera.FocalY());
  const Eigen::Vector2d u = Undistort(camera, d);
  return Eigen::Vector3d(u.x(), u.y(), 1.0);
}

}  // namespace geoalign
