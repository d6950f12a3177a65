#include "georef/sh_rotation.h"

#include <Eigen/Dense>
#include <cmath>
#include <stdexcept>
#include <vector>

namespace geoalign {

namespace {

// The reference implementation's constants (utils/sh_utils.py).
constexpr double kC0 = 0.28209479177387814;
constexpr double kC1 = 0.4886025119029199;
constexpr double kC2[5] = {1.0925484305920792, -1.0925484305920792, 0.31539156525252005,
                           -1.0925484305920792, 0.5462742152960396};
constexpr double kC3[7] = {-0.5900435899266435, 2.890611442640554,   -0.4570457994644658,
                           0.3731763325901154,  -0.4570457994644658, 1.445305721320277,
                           -0.5900435899266435};

// Fixed, well-spread unit directions (Fibonacci sphere).
const std::vector<Eigen::Vector3d>& SampleDirections() {
  static const std::vector<Eigen::Vector3d> dirs = [] {
    std::vector<Eigen::Vector3d> d;
    const int n = 64;
    const double golden = M_PI * (3.0 - std::sqrt(5.0));
    for (int i = 0; i < n; ++i) {
      const double z = 1.0 - (i + 0.5) * 2.0 / n;
      const double r = std::sqrt(1.0 - z * z);
      d.emplace_back(r * std::cos(golden * i), r * std::sin(golden * i), z);
    }
    return d;
  }();
  return dirs;
}

// Rows: sample directions; columns: the 2l+1 basis functions of degree l.
Eigen::MatrixXd BasisOfDegree(int l, const std::vector<Eigen::Vector3d>& dirs) {
  const int first = l * l, count = 2 * l + 1;
  Eigen::MatrixXd a(dirs.size(), count);
  double y[16];
  for (size_t i = 0; i < dirs.size(); ++i) {
    EvaluateShBasis(l, dirs[i], y);
    for (int k = 0; k < count; ++k) a(i, k) = y[first + k];
  }
  return a;
}

}  // namespace

void EvaluateShBasis(int degree, const Eigen::Vector3d& d, double* out) {
  if (degree < 0 || degree > 3) throw std::invalid_argument("SH degree must be 0..3");
  const double x = d.x(), y = d.y(), z = d.z();
  out[0] = kC0;
  if (degree < 1) return;
  out[1] = -kC1 * y;
  out[2] = kC1 * z;
  out[3] = -kC1 * x;
  if (degree < 2) return;
  const double xx = x * x, yy = y * y, zz = z * z, xy = x * y, yz = y * z, xz = x * z;
  out[4] = kC2[0] * xy;
  out[5] = kC2[1] * yz;
  out[6] = kC2[2] * (2.0 * zz - xx - yy);
  out[7] = kC2[3] * xz;
  out[8] = kC2[4] * (xx - yy);
  if (degree < 3) return;
  out[9] = kC3[0] * y * (3 * xx - yy);
  out[10] = kC3[1] * xy * z;
  out[11] = kC3[2] * y * (4 * zz - xx - yy);
  out[12] = kC3[3] * z * (2 * zz - 3 * xx - 3 * yy);
  out[13] = kC3[4] * x * (4 * zz - xx - yy);
  out[14] = kC3[5] * z * (xx - yy);
  out[15] = kC3[6] * x * (xx - 3 * yy);
}

Eigen::Vector3d EvaluateSh(int degree, const float* sh, const Eigen::Vector3d& dir) {
  double y[16];
  EvaluateShBasis(degree, dir.normalized(), y);
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  const int k_count = (degree + 1) * (degree + 1);
  for (int k = 0; k < k_count; ++k) {
    for (int ch = 0; ch < 3; ++ch) c[ch] += y[k] * sh[k * 3 + ch];
  }
  return c;
}

ShRotation::ShRotation(const Eigen::Matrix3d& rotation) {
  const std::vector<Eigen::Vector3d>& dirs = SampleDirections();
  std::vector<Eigen::Vector3d> rotated_dirs;
  const Eigen::Matrix3d r_inv = rotation.transpose();
  for (const Eigen::Vector3d& d : dirs) rotated_dirs.push_back(r_inv * d);
  per_degree[0] = Eigen::MatrixXd::Identity(1, 1);
  for (int l = 1; l <= 3; ++l) {
    // A = Y_l(d_i), B = Y_l(R^-1 d_i) = A M^T; f'(d) = c^T Y(R^-1 d) = (M^T c)^T Y(d).
    static const std::array<Eigen::MatrixXd, 4> pinv = [] {
      std::array<Eigen::MatrixXd, 4> p;
      for (int k = 1; k <= 3; ++k) {
        const Eigen::MatrixXd a = BasisOfDegree(k, SampleDirections());
        p[k] = a.completeOrthogonalDecomposition().pseudoInverse();
      }
      return p;
    }();
    const Eigen::MatrixXd b = BasisOfDegree(l, rotated_dirs);
    per_degree[l] = pinv[l] * b;  // = M^T
  }
}

void ShRotation::Apply(int degree, float* sh) const {
  for (int l = 1; l <= degree; ++l) {
    const int first = l * l, count = 2 * l + 1;
    const Eigen::MatrixXd& m = per_degree[l];
    for (int ch = 0; ch < 3; ++ch) {
      double in[7], res[7];
      for (int k = 0; k < count; ++k) in[k] = sh[(first + k) * 3 + ch];
      for (int r = 0; r < count; ++r) {
        double acc = 0;
        for (int k = 0; k < count; ++k) acc += m(r, k) * in[k];
        res[r] = acc;
      }
      for (int r = 0; r < count; ++r) sh[(first + r) * 3 + ch] = static_cast<float>(res[r]);
    }
  }
}

}  // namespace geoalign
