// georef's splat transform (positions, quaternions, log-scales and the SH
// coefficients of degrees 1-3) checked through render's rasterizer: a
// rotated scene seen from the rotated camera renders the same image as the
// original (issue 7: PSNR >= 40 dB), and the same scene with the SH left
// unrotated does not (so the test can fail).
#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "georef/apply.h"
#include "render/splat_rasterizer.h"
#include "render/view.h"

namespace geoalign {
namespace {

GaussianSplats RandomScene(int n, int degree, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> pos(-1.0f, 1.0f), u(-1.0f, 1.0f);
  std::normal_distribution<float> sh(0.0f, 0.6f);
  GaussianSplats s;
  s.sh_degree = degree;
  const int k = s.NumShCoefficients();
  for (int i = 0; i < n; ++i) {
    for (int d = 0; d < 3; ++d) s.positions.push_back(pos(rng));
    for (int c = 0; c < k * 3; ++c) s.sh.push_back(sh(rng));
    s.opacity_logit.push_back(1.5f + u(rng));
    for (int d = 0; d < 3; ++d) s.log_scales.push_back(std::log(0.04f + 0.05f * (u(rng) + 1.0f)));
    Eigen::Vector4f q(u(rng), u(rng), u(rng), u(rng));
    q.normalize();
    for (int d = 0; d < 4; ++d) s.rotations.push_back(q[d]);
  }
  return s;
}

ImageU8 Render(const GaussianSplats& s, const Rigid3& cam_from_world) {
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

double Psnr(const ImageU8& a, const ImageU8& b) {
  double se = 0;
  size_t n = 0;
  for (size_t i = 0; i < a.data.size(); ++i) {
    if (i % 4 == 3) continue;  // colour channels
    const double d = double(a.data[i]) - double(b.data[i]);
    se += d * d;
    ++n;
  }
  const double mse = se / n;
  return mse <= 0 ? 99.0 : 10.0 * std::log10(255.0 * 255.0 / mse);
}

TEST(ShRotationThroughRenderer, RotatedSceneFromRotatedViewMatches) {
  // Camera 4 units in front of the scene looking at it (camera +z towards the origin).
  const Rigid3 cam_from_world(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0, 0, 4));
  for (int degree : {1, 2, 3}) {
    const GaussianSplats original = RandomScene(400, degree, 17 + degree);
    const Sim3 rotated_from_original(
        1.0,
        Eigen::Quaterniond(Eigen::AngleAxisd(0.9, Eigen::Vector3d(0.3, -1.0, 0.4).normalized())),
        Eigen::Vector3d::Zero());
    GaussianSplats rotated = original;
    TransformSplats(rotated_from_original, &rotated, Eigen::Vector3d::Zero());
    // The camera moves with the scene: cam_from_rotated = cam_from_world * original_from_rotated.
    const Rigid3 original_from_rotated(rotated_from_original.rotation.conjugate(),
                                       Eigen::Vector3d::Zero());
    const ImageU8 a = Render(original, cam_from_world);
    const ImageU8 b = Render(rotated, cam_from_world * original_from_rotated);
    const double psnr = Psnr(a, b);
    EXPECT_GE(psnr, 40.0) << "degree " << degree;

    GaussianSplats sh_not_rotated = rotated;
    sh_not_rotated.sh = original.sh;
    const double psnr_wrong =
        Psnr(a, Render(sh_not_rotated, cam_from_world * original_from_rotated));
    EXPECT_LT(psnr_wrong, psnr - 5.0)
        << "degree " << degree << ": the SH rotation made no difference";
    std::printf("degree %d: PSNR %.1f dB with SH rotated, %.1f dB without\n", degree, psnr,
                psnr_wrong);
  }
}

}  // namespace
}  // namespace geoalign
