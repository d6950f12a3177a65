#pragma once
// The real spherical-harmonics basis of the 3D Gaussian splatting reference
// implementation (utils/sh_utils.py, `eval_sh`), degrees 0 to 3: its
// constants and its sign convention (degree 1 is -C1 y, +C1 z, -C1 x, ...).
// One definition for the renderer (render/, in float) and the SH rotation
// (georef/, in double), so the two can never disagree on a sign.
// Header-only; std only.

namespace geoalign {

// Coefficients per colour channel for an SH degree: (degree + 1)^2.
constexpr int NumShBasis(int degree) { return (degree + 1) * (degree + 1); }

namespace sh_basis {

constexpr double kC0 = 0.28209479177387814;
constexpr double kC1 = 0.4886025119029199;
constexpr double kC2[5] = {1.0925484305920792, -1.0925484305920792, 0.31539156525252005,
                           -1.0925484305920792, 0.5462742152960396};
constexpr double kC3[7] = {-0.5900435899266435, 2.890611442640554,   -0.4570457994644658,
                           0.3731763325901154,  -0.4570457994644658, 1.445305721320277,
                           -0.5900435899266435};

}  // namespace sh_basis

// The basis at a unit direction (x, y, z): out[k] for k = 0 ..
// NumShBasis(degree) - 1, in the reference's order. `degree` must be 0..3
// (the caller checks; higher degrees are evaluated as 3). T = float or
// double; the constants are rounded to T.
template <typename T>
inline void ShBasis(int degree, T x, T y, T z, T* out) {
  using namespace sh_basis;  // NOLINT(google-build-using-namespace): the table of constants, in
                             // this function only
  out[0] = static_cast<T>(kC0);
  if (degree < 1) return;
  out[1] = -static_cast<T>(kC1) * y;
  out[2] = static_cast<T>(kC1) * z;
  out[3] = -static_cast<T>(kC1) * x;
  if (degree < 2) return;
  const T xx = x * x, yy = y * y, zz = z * z, xy = x * y, yz = y * z, xz = x * z;
  out[4] = static_cast<T>(kC2[0]) * xy;
  out[5] = static_cast<T>(kC2[1]) * yz;
  out[6] = static_cast<T>(kC2[2]) * (T(2) * zz - xx - yy);
  out[7] = static_cast<T>(kC2[3]) * xz;
  out[8] = static_cast<T>(kC2[4]) * (xx - yy);
  if (degree < 3) return;
  out[9] = static_cast<T>(kC3[0]) * y * (T(3) * xx - yy);
  out[10] = static_cast<T>(kC3[1]) * xy * z;
  out[11] = static_cast<T>(kC3[2]) * y * (T(4) * zz - xx - yy);
  out[12] = static_cast<T>(kC3[3]) * z * (T(2) * zz - T(3) * xx - T(3) * yy);
  out[13] = static_cast<T>(kC3[4]) * x * (T(4) * zz - xx - yy);
  out[14] = static_cast<T>(kC3[5]) * z * (xx - yy);
  out[15] = static_cast<T>(kC3[6]) * x * (xx - T(3) * yy);
}

// sum_k basis[k] * sh[k * 3 + c] per channel c (coefficients k-major, three
// channels), without the renderer's +0.5 offset.
template <typename T, typename C>
inline void ShDot(int degree, const T* basis, const C* sh, T rgb[3]) {
  rgb[0] = rgb[1] = rgb[2] = T(0);
  const int n = NumShBasis(degree);
  for (int k = 0; k < n; ++k) {
    for (int c = 0; c < 3; ++c) rgb[c] += basis[k] * static_cast<T>(sh[k * 3 + c]);
  }
}

}  // namespace geoalign
