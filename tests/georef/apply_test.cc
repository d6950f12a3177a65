#include "georef/apply.h"

#include <gtest/gtest.h>

#include "core/camera.h"

namespace geoalign {
namespace {

const Sim3 kT(3.0,
              Eigen::Quaterniond(Eigen::AngleAxisd(0.7,
                                                   Eigen::Vector3d(0.2, -0.3, 1).normalized())),
              Eigen::Vector3d(500123.25, 4312345.5, 2501.0));

TEST(TransformPosedImage, CentreMapsAndProjectionsAreUnchanged) {
  PosedImage im;
  im.camera.params = {800, 400, 300};
  im.cam_from_world =
      Rigid3(Eigen::Quaterniond(Eigen::AngleAxisd(2.0, Eigen::Vector3d(1, 1, 0).normalized())),
             Eigen::Vector3d(0.5, -1, 4));
  const Eigen::Vector3d c0 = CameraCenter(im);
  const std::vector<Eigen::Vector3d> points = {{0.1, 0.2, 0.3}, {-1, 2, 0.5}, {3, -2, 1}};
  std::vector<Eigen::Vector2d> before;
  for (const auto& p : points) {
    const Eigen::Vector3d x = im.cam_from_world * p;
    before.push_back(x.head<2>() / x.z());
  }
  TransformPosedImage(kT, &im);
  EXPECT_LT((CameraCenter(im) - kT * c0).norm(), 1e-6);
  for (size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector3d x = im.cam_from_world * (kT * points[i]);
    EXPECT_LT((x.head<2>() / x.z() - before[i]).norm(), 1e-9);
  }
}

TEST(TransformPointCloud, KeepsLargeCoordinatesInTheOrigin) {
  PointCloud cloud;
  cloud.origin = Eigen::Vector3d(1, 2, 3);
  cloud.positions = {{0, 0, 0}, {1, 0, 0}, {0, 0, 2}};
  cloud.normals = {Eigen::Vector3f(0, 0, 1), Eigen::Vector3f(0, 0, 1), Eigen::Vector3f(1, 0, 0)};
  const PointCloud before = cloud;
  TransformPointCloud(kT, &cloud);
  EXPECT_EQ(cloud.origin.x(), std::round((kT * before.origin).x()));
  for (size_t i = 0; i < cloud.size(); ++i) {
    EXPECT_LT(
        (cloud.origin + cloud.positions[i] - kT * (before.origin + before.positions[i])).norm(),
        1e-8);
    EXPECT_LT(cloud.positions[i].norm(), 20.0);
    EXPECT_LT(
        (cloud.normals[i].cast<double>() - kT.rotation * before.normals[i].cast<double>()).norm(),
        1e-6);
  }
  TriangleMesh mesh;
  mesh.vertices = {{0, 0, 0}, {1, 1, 1}};
  TransformMesh(kT, &mesh, Eigen::Vector3d(500000, 4312000, 2500));
  EXPECT_LT((mesh.origin + mesh.vertices[1] - kT * Eigen::Vector3d(1, 1, 1)).norm(), 1e-8);
}

}  // namespace
}  // namespace geoalign
