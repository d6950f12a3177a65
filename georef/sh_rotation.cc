#include "georef/sh_rotation.h"

#include <cmath>
#include <stdexcept>
#include <vector>

#include <Eigen/Dense>

#include "core/sh_basis.h"

namespace geoalign {

namespace {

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
  ShBasis(degree, d.x(), d.y(), d.z(), out);
}

Eigen::Vector3d EvaluateSh(int degree, const float* sh, const Eigen::Vector3d& dir) {
  double y[16];
  EvaluateShBasis(degree, dir.normalized(), y);
  Eigen::Vector3d c;
  ShDot(degree, y, sh, c.data());
  return c;
}

ShRotation::ShRotation(const Eigen::Matrix3d& rotation) {
  const std::vector<Eigen::Vector3d>& dirs = SampleDirections();
  std::vector<Eigen::Vector3d> rotated_dirs;
  rotated_dirs.reserve(dirs.size());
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
