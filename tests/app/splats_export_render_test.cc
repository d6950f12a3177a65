// The splats' export in the output CRS (georef/splats_export.h) through the
// renderer: the exported splats seen from the camera carried into the CRS
// render the same image as the model's splats from the original camera
// (view-dependent colour of degrees 1-3 included); with the SH coefficients
// left unrotated they do not (so the test can fail).
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <random>

#include <gtest/gtest.h>

#include "georef/apply.h"
#include "georef/splats_export.h"
#include "render/splat_rasterizer.h"
#include "render/view.h"
#include "tests/georef/synthetic_georef.h"

namespace geoalign {
namespace {

namespace fs = std::filesystem;

GaussianSplats Scene(int degree, const Eigen::Vector3d& center, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  std::normal_distribution<float> sh(0.0f, 0.7f);
  GaussianSplats s;
  s.origin = center;
  s.sh_degree = degree;
  for (int i = 0; i < 300; ++i) {
    for (int d = 0; d < 3; ++d) s.positions.push_back(u(rng));
    for (int c = 0; c < s.NumShCoefficients() * 3; ++c) s.sh.push_back(sh(rng));
    s.opacity_logit.push_back(1.5f + u(rng));
    for (int d = 0; d < 3; ++d) s.log_scales.push_back(std::log(0.04f + 0.05f * (u(rng) + 1)));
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
    if (i % 4 == 3) continue;
    const double d = double(a.data[i]) - double(b.data[i]);
    se += d * d;
    ++n;
  }
  const double mse = se / static_cast<double>(n);
  return mse <= 0 ? 99.0 : 10.0 * std::log10(255.0 * 255.0 / mse);
}

TEST(SplatsExportThroughRenderer, ExportedSplatsFromTheCarriedCameraMatch) {
  const fs::path dir = fs::path(GEOALIGN_TEST_TMP_DIR) / "splats_export_render";
  fs::remove_all(dir);
  const auto s = testing_georef::MakeSyntheticGeoref(dir);
  GeorefOptions options;
  options.ground_height_m = s.h0;
  const GeorefResult g =
      ComputeGeoref(testing_georef::InputsOf(s), *GeoRaster::Open(s.satellite_tif), options);
  const Eigen::Vector3d center = g.leveled_from_model.Inverse() * Eigen::Vector3d(5, -3, 0);
  // The camera 4 model units from the scene, looking at it.
  PosedImage cam;
  cam.cam_from_world = Rigid3(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0, 0, 4) - center);
  PosedImage cam_crs = cam;
  Sim3 crs_local_from_model = g.crs_from_model;
  crs_local_from_model.translation -= g.crs_offset;
  TransformPosedImage(crs_local_from_model, &cam_crs);
  for (int degree : {1, 2, 3}) {
    const GaussianSplats model = Scene(degree, center, 40 + degree);
    GaussianSplats crs = SplatsInCrs(model, g);
    crs.origin -= g.crs_offset;  // the camera's frame: CRS minus the offset
    const ImageU8 want = Render(model, cam.cam_from_world);
    const double psnr = Psnr(want, Render(crs, cam_crs.cam_from_world));
    GaussianSplats unrotated = crs;
    unrotated.sh = model.sh;
    const double psnr_unrotated = Psnr(want, Render(unrotated, cam_crs.cam_from_world));
    std::printf("degree %d: PSNR %.1f dB exported, %.1f dB with the SH unrotated\n", degree, psnr,
                psnr_unrotated);
    EXPECT_GE(psnr, 40.0) << "degree " << degree;
    EXPECT_LT(psnr_unrotated, psnr - 5.0) << "degree " << degree;
  }
}

}  // namespace
}  // namespace geoalign
