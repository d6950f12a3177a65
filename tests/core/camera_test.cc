#include "core/camera.h"

#include <gtest/gtest.h>

namespace geoalign {
namespace {

Camera MakeCamera(CameraModelId model, std::vector<double> params) {
  Camera c;
  c.model = model;
  c.width = 200;
  c.height = 160;
  c.params = std::move(params);
  return c;
}

// Values computed by hand from COLMAP's camera_models.h formulas.
TEST(Camera, SimpleRadialKnownValue) {
  const Camera c = MakeCamera(CameraModelId::kSimpleRadial, {100, 50, 40, 0.1});
  const Eigen::Vector2d xy = ImgFromCam(c, Eigen::Vector3d(0.2, -0.1, 1.0));
  EXPECT_NEAR(xy.x(), 70.1, 1e-12);
  EXPECT_NEAR(xy.y(), 29.95, 1e-12);
}

TEST(Camera, OpenCVKnownValue) {
  const Camera c =
      MakeCamera(CameraModelId::kOpenCV, {200, 210, 100, 80, 0.05, -0.01, 0.001, -0.002});
  const Eigen::Vector2d xy = ImgFromCam(c, Eigen::Vector3d(0.6, 0.4, 2.0));
  EXPECT_NEAR(xy.x(), 160.27986, 1e-9);
  EXPECT_NEAR(xy.y(), 122.259602, 1e-9);
}

TEST(Camera, PinholeKnownValue) {
  const Camera c = MakeCamera(CameraModelId::kPinhole, {300, 310, 99.5, 79.5});
  const Eigen::Vector2d xy = ImgFromCam(c, Eigen::Vector3d(1, -2, 10));
  EXPECT_NEAR(xy.x(), 129.5, 1e-12);
  EXPECT_NEAR(xy.y(), 17.5, 1e-12);
}

TEST(Camera, BehindCameraIsNotFinite) {
  const Camera c = MakeCamera(CameraModelId::kSimplePinhole, {100, 50, 40});
  EXPECT_FALSE(ImgFromCam(c, Eigen::Vector3d(0, 0, -1)).allFinite());
}

TEST(Camera, ProjectUnprojectRoundTripEveryModel) {
  const std::vector<Camera> cams = {
      MakeCamera(CameraModelId::kSimplePinhole, {150, 100, 80}),
      MakeCamera(CameraModelId::kPinhole, {150, 160, 100, 80}),
      MakeCamera(CameraModelId::kSimpleRadial, {150, 100, 80, -0.08}),
      MakeCamera(CameraModelId::kRadial, {150, 100, 80, -0.1, 0.02}),
      MakeCamera(CameraModelId::kOpenCV, {150, 160, 100, 80, -0.1, 0.02, 0.001, -0.0015}),
  };
  for (const Camera& c : cams) {
    std::string error;
    ASSERT_TRUE(c.IsValid(&error)) << error;
    for (double x = 0; x <= 200; x += 20) {
      for (double y = 0; y <= 160; y += 20) {
        const Eigen::Vector3d ray = CamFromImg(c, Eigen::Vector2d(x, y));
        const Eigen::Vector2d back = ImgFromCam(c, ray * 3.0);
        EXPECT_NEAR(back.x(), x, 1e-8) << CameraModelName(c.model);
        EXPECT_NEAR(back.y(), y, 1e-8) << CameraModelName(c.model);
      }
    }
  }
}

TEST(Camera, NamesAndIdsMatchColmap) {
  EXPECT_EQ(CameraModelName(CameraModelFromId(0)), "SIMPLE_PINHOLE");
  EXPECT_EQ(CameraModelName(CameraModelFromId(4)), "OPENCV");
  EXPECT_EQ(CameraModelFromName("RADIAL"), CameraModelId::kRadial);
  EXPECT_EQ(CameraModelNumParams(CameraModelId::kOpenCV), 8);
  EXPECT_THROW(CameraModelFromName("FISHEYE"), std::invalid_argument);
  EXPECT_THROW(CameraModelFromId(9), std::invalid_argument);
}

TEST(Camera, ValidationNamesTheProblem) {
  const Camera c = MakeCamera(CameraModelId::kOpenCV, {1, 2, 3});
  std::string error;
  EXPECT_FALSE(c.IsValid(&error));
  EXPECT_EQ(error, "OPENCV needs 8 parameters, got 3");
}

TEST(Camera, PixelConventionOffset) {
  EXPECT_EQ(PixelFromColmap(Eigen::Vector2d(0.5, 0.5)), Eigen::Vector2d(0, 0));
  EXPECT_EQ(ColmapFromPixel(Eigen::Vector2d(0, 0)), Eigen::Vector2d(0.5, 0.5));
}

}  // namespace
}  // namespace geoalign
