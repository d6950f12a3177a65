#pragma once
// Rotation of real spherical-harmonic colour coefficients, degrees 1-3, in
// the basis and sign convention of the 3D Gaussian splatting reference
// implementation (its `eval_sh`: C1 = 0.4886..., the terms -C1*y, +C1*z,
// -C1*x for degree 1, and so on).
//
// Rotating a splat by R must turn its colour function f(d) into
// f'(d) = f(R^-1 d). The degree-l basis spans a rotation-invariant space, so
// Y_l(R^-1 d) = M_l(R) Y_l(d) for one (2l+1)x(2l+1) matrix (the Wigner D
// matrix in this basis), and the coefficients transform as c'_l = M_l^T c_l.
// M_l is computed exactly by projecting the basis on a fixed set of
// directions (least squares on an invariant subspace is exact), which ties it
// to the very basis functions used for rendering, signs included.

#include <array>

#include <Eigen/Core>

namespace geoalign {

// The 3DGS basis at a unit direction: out[k], k = 0..(degree+1)^2-1.
void EvaluateShBasis(int degree, const Eigen::Vector3d& dir, double* out);

// The colour (before the +0.5 offset) of coefficients `sh` (k-major, 3
// channels: sh[k * 3 + c]) at direction `dir` (normalised here).
Eigen::Vector3d EvaluateSh(int degree, const float* sh, const Eigen::Vector3d& dir);

// Per degree l = 1..3, the matrix acting on that degree's coefficients:
// c'_l = coefficient_from_rotation[l] * c_l. Entry 0 is the 1x1 identity.
struct ShRotation {
  std::array<Eigen::MatrixXd, 4> per_degree;
  explicit ShRotation(const Eigen::Matrix3d& rotation);
  // Rotates one splat's coefficients in place (k-major, 3 channels).
  void Apply(int degree, float* sh) const;
};

}  // namespace geoalign
