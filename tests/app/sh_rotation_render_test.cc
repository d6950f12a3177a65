// georef's splat transform (positions, quaternions, log-scales and the SH
// coefficients of degrees 1-3) checked through render's rasterizer: a
// rotated scene seen from the rotated camera renders the same image as the
// original (issue 7: PSNR >= 40 dB), and the same scene with the SH left
// unrotated does not (so the test can fail).
#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "georef/apply.h"
#include "tests/app/splat_scene.h"

namespace geoalign {
namespace {

using testing_splats::Psnr;
using testing_splats::RandomScene;
using testing_splats::Render;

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
