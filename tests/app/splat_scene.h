#pragma once
// Shared by the splat tests that check transforms through the renderer: a
// random splat scene with view-dependent colour, its render from a small
// pinhole camera, and the PSNR of two renders' colour channels.
#include <cmath>
#include <cstdint>
#include <random>

#include "render/splat_rasterizer.h"
#include "render/view.h"

namespace geoalign {
namespace testing_splats {

// `n` splats in the cube [-1, 1]^3 around `center`, SH of `degree`.
inline GaussianSplats RandomScene(int n, int degree, uint32_t seed,
                                  const Eigen::Vector3d& center = Eigen::Vector3d::Zero()) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  std::normal_distribution<float> sh(0.0f, 0.6f);
  GaussianSplats s;
  s.origin = center;
  s.sh_degree = degree;
  const int k = s.NumShCoefficients();
  for (int i = 0; i < n; ++i) {
    for (int d = 0; d < 3; ++d) s.positions.push_back(u(rng));
    for (int c = 0; c < k * 3; ++c) s.sh.push_back(sh(rng));
    s.opacity_logit.push_back(1.5f + u(rng));
    for (int d = 0; d < 3; ++d) s.log_scales.push_back(std::log(0.04f + 0.05f * (u(rng) + 1.0f)));
    Eigen::Vector4f q(u(rng), u(rng), u(rng), u(rng));
    q.normalize();
    for (int d = 0; d < 4; ++d) s.rotations.push_back(q[d]);
  }
  return s;
}

// A 256 x 192 pinhole render (focal 220 px).
inline ImageU8 Render(const GaussianSplats& s, const Rigid3& cam_from_world) {
  PinholeView view;
  view.camera.model = CameraModelId::kPinhole;
  view.camera.width = 256;
  view.camera.height = 192;
  view.camera.params = {220, 220, 128, 96};
  view.cam_from_world = cam_from_world;
  RgbaImageF img;
  RenderSplats(s, view, SplatRenderOptions(), &img);
  return ToRgbaU8(img);
}

// PSNR (dB) of the colour channels; 99 when identical.
inline double Psnr(const ImageU8& a, const ImageU8& b) {
  double se = 0;
  size_t n = 0;
  for (size_t i = 0; i < a.data.size(); ++i) {
    if (i % 4 == 3) continue;  // colour channels
    const double d = double(a.data[i]) - double(b.data[i]);
    se += d * d;
    ++n;
  }
  const double mse = se / static_cast<double>(n);
  return mse <= 0 ? 99.0 : 10.0 * std::log10(255.0 * 255.0 / mse);
}

}  // namespace testing_splats
}  // namespace geoalign
