#pragma once
// A CPU rasterizer of 3D Gaussian splats, compositing as the reference
// implementation of 3D Gaussian splatting does (contract.md, `render`):
//
// - each Gaussian (mean mu, covariance R S S^T R^T with S = diag(exp(log
//   scale)), R from the normalised quaternion w x y z) is projected with the
//   EWA approximation: 2D covariance J W Sigma W^T J^T plus 0.3 px^2 on the
//   diagonal, J the Jacobian of the view's projection at mu (constant for the
//   orthographic nadir view; the reference's pinhole Jacobian with its 1.3 x
//   field-of-view clamp for a pinhole view);
// - colour = max(0, 0.5 + SH(view direction)) with the reference's real SH
//   basis and constants (degree 0: 0.5 + 0.2820948 f_dc); the direction is
//   (0, 0, -1) for the nadir view and mu - camera centre for a pinhole view;
// - per pixel, front to back by depth (ties by splat index):
//   alpha = min(0.99, sigmoid(opacity) * exp(-d^T S2^-1 d / 2)), skipped when
//   under 1/255; a splat that would bring the transmittance T under 1e-4
//   ends the pixel (and is not added); C += colour * alpha * T.
// - output RGB = C + T * background, A = 1 - T.
//
// Every Gaussian reaches exactly the pixels where its alpha can pass the
// 1/255 cut (the ellipse d^T S2^-1 d <= 2 ln(255 sigmoid(opacity))), so the
// image equals the per-pixel formula evaluated with every Gaussian.
//
// Work (projection, binning and tiles parallel on core ParallelFor; no
// per-pixel heap use):
// project every splat (one 64-byte record each), sort the visible ones once
// by (depth, index), bin them in that order into 16x16 tiles (each splat only
// into the tiles its ellipse reaches, 4-byte entries), so every tile's list
// is already front to back; then tiles in parallel, 8 pixels of a row at a
// time (GCC vector extensions with a polynomial exp within 2 ulp of
// std::exp; an AVX2+FMA build of the same code chosen at run time when the
// CPU has it, else the x86-64 baseline build).

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/image.h"
#include "core/scene.h"
#include "render/view.h"

namespace geoalign {

// Linear 0..1 RGBA, 4 floats per pixel, row-major.
struct RgbaImageF {
  int width = 0;
  int height = 0;
  std::vector<float> data;
  float* Pixel(int x, int y) { return &data[(static_cast<size_t>(y) * width + x) * 4]; }
  const float* Pixel(int x, int y) const { return &data[(static_cast<size_t>(y) * width + x) * 4]; }
};

// RGBA 8 bits (values clamped to 0..1, rounded), rows split among
// num_threads threads (0 = all cores).
ImageU8 ToRgbaU8(const RgbaImageF& image, int num_threads = 0);

struct SplatRenderOptions {
  Eigen::Vector3f background = Eigen::Vector3f::Zero();  // 0..1 RGB
  float low_pass_px2 = 0.3f;  // added to the 2D covariance's diagonal (contract)
  int num_threads = 0;        // 0 = all cores
  // Use the AVX2+FMA compositor when the CPU has it; false: always the
  // baseline (x86-64 SSE2) build of the same code. The images agree to
  // float rounding.
  bool cpu_dispatch = true;
  // The footprint cap, which bounds the work of degenerate inputs (thousands
  // of splats each covering much of the view): a splat whose pixel box (where
  // its alpha can reach 1/255) covers more than `huge_view_fraction` of the
  // view's pixels is huge; huge splats are composited front to back until
  // their boxes add up to `max_huge_work_px` pixels, the rest are clipped
  // (left out, counted in the report). A render with few huge splats (every
  // ordinary one) is unchanged; the default is about a second of work.
  double huge_view_fraction = 1.0 / 16;
  int64_t max_huge_work_px = int64_t{1} << 30;
  bool IsValid(std::string* error) const;
};

struct SplatRenderReport {
  int64_t num_splats = 0;
  int64_t num_visible = 0;       // reached at least one pixel's bounding box
  int64_t num_tile_entries = 0;  // (splat, tile) pairs composited
  int64_t num_evaluations = 0;   // (pixel, splat) Gaussian evaluations (exp calls)
  int64_t num_blended = 0;       // of which passed the 1/255 cut and were blended
  int64_t num_huge = 0;          // splats over the footprint cap's view fraction
  int64_t num_clipped = 0;       // of which left out (past max_huge_work_px)
  std::string kernel;            // the compositor used: "avx2+fma" or "baseline"
  double preprocess_s = 0;       // projection (EWA, SH colour)
  double sort_s = 0;             // the global depth sort
  double binning_s = 0;          // tile lists
  double composite_s = 0;
  int64_t work_bytes = 0;  // the rasterizer's own buffers (not the image, not the splats)
};

// Renders `splats` (world = origin + position) into `image` (resized to the
// view). Throws std::invalid_argument for invalid options/views or
// inconsistent splat arrays.
SplatRenderReport RenderSplats(const GaussianSplats& splats, const NadirView& view,
                               const SplatRenderOptions& options, RgbaImageF* image);
SplatRenderReport RenderSplats(const GaussianSplats& splats, const PinholeView& view,
                               const SplatRenderOptions& options, RgbaImageF* image);

// The colour of one splat for a unit view direction, before the 0 clamp:
// 0.5 + sum_k basis_k(dir) * sh[k] per channel (the reference's basis).
// `sh` holds (degree + 1)^2 x 3 coefficients, k-major.
Eigen::Vector3f EvalShColor(int degree, const float* sh, const Eigen::Vector3f& dir);

}  // namespace geoalign
