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
#include "tests/app/splat_scene.h"
#include "tests/georef/synthetic_georef.h"

namespace geoalign {
namespace {

namespace fs = std::filesystem;
using testing_splats::Psnr;
using testing_splats::RandomScene;
using testing_splats::Render;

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
    const GaussianSplats model = RandomScene(300, degree, 40 + degree, center);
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
