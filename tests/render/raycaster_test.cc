// The Embree ray caster: exact hits against known geometry, and a rendered
// pinhole photo of a textured plane against the plane's homography warp.
#include "render/raycaster.h"

#include <cmath>
#include <memory>
#include <random>
#include <vector>

#include <gtest/gtest.h>

namespace geoalign {
namespace {

// A square [-s, s]^2 at height z, uv = ((x+s)/2s, (y+s)/2s), two triangles.
TriangleMesh Square(double s, double z, MeshAttributes* attributes) {
  TriangleMesh mesh;
  mesh.vertices = {{-s, -s, z}, {s, -s, z}, {s, s, z}, {-s, s, z}};
  mesh.faces = {{0, 1, 2}, {0, 2, 3}};
  attributes->uvs = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
  attributes->face_materials = {7, 8};
  return mesh;
}

// Axis-aligned box [lo, hi], 12 triangles.
TriangleMesh Box(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
  TriangleMesh mesh;
  for (int i = 0; i < 8; ++i) {
    mesh.vertices.emplace_back(i & 1 ? hi.x() : lo.x(), i & 2 ? hi.y() : lo.y(),
                               i & 4 ? hi.z() : lo.z());
  }
  const int quads[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4},
                           {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& q : quads) {
    mesh.faces.emplace_back(q[0], q[1], q[2]);
    mesh.faces.emplace_back(q[0], q[2], q[3]);
  }
  return mesh;
}

TEST(RayCaster, VerticalRayHitsPlaneExactly) {
  RayCaster caster;
  MeshAttributes attributes;
  const TriangleMesh plane = Square(10, 2.5, &attributes);
  EXPECT_EQ(caster.AddMesh(plane, attributes), 0);
  caster.Commit();
  Ray ray;
  ray.origin = Eigen::Vector3d(3, -4, 100);
  ray.direction = Eigen::Vector3d(0, 0, -1);
  const RayHit hit = caster.Intersect(ray);
  ASSERT_TRUE(hit.hit);
  EXPECT_NEAR(hit.distance, 97.5, 1e-5);
  EXPECT_NEAR(hit.position.x(), 3.0, 1e-9);
  EXPECT_NEAR(hit.position.y(), -4.0, 1e-9);
  EXPECT_NEAR(hit.position.z(), 2.5, 1e-5);
  EXPECT_NEAR(hit.normal.z(), 1.0, 1e-6);  // facing the ray
  EXPECT_NEAR(hit.uv.x(), 0.65, 1e-6);
  EXPECT_NEAR(hit.uv.y(), 0.3, 1e-6);
  EXPECT_EQ(hit.geometry_id, 0);
  // (3, -4) lies below the diagonal x = y: the first triangle.
  EXPECT_EQ(hit.primitive_id, 0);
  EXPECT_EQ(hit.material_id, 7);

  ray.origin = Eigen::Vector3d(-3, 4, 100);
  EXPECT_EQ(caster.Intersect(ray).material_id, 8);
  ray.origin = Eigen::Vector3d(30, 0, 100);  // outside the square
  EXPECT_FALSE(caster.Intersect(ray).hit);
  ray.origin = Eigen::Vector3d(0, 0, 100);
  ray.t_far = 50;  // plane beyond t_far
  EXPECT_FALSE(caster.Intersect(ray).hit);
  EXPECT_FALSE(caster.Occluded(ray));
  ray.t_far = 200;
  EXPECT_TRUE(caster.Occluded(ray));
}

TEST(RayCaster, ObliqueRaysHitBoxFacesExactly) {
  RayCaster caster;
  caster.AddMesh(Box({-1, -2, 0}, {1, 2, 3}));
  caster.Commit();
  EXPECT_NEAR(caster.BoundsMax().z(), 3.0, 1e-6);
  EXPECT_NEAR(caster.BoundsMin().y(), -2.0, 1e-6);
  // From +x towards the box along (-1, 0, -0.5)/|.|: enters x = 1 at z = 2.
  Ray ray;
  ray.origin = Eigen::Vector3d(5, 0.5, 4);
  ray.direction = Eigen::Vector3d(-1, 0, -0.25).normalized();
  RayHit hit = caster.Intersect(ray);
  ASSERT_TRUE(hit.hit);
  EXPECT_NEAR(hit.position.x(), 1.0, 1e-5);
  EXPECT_NEAR(hit.position.y(), 0.5, 1e-5);
  EXPECT_NEAR(hit.position.z(), 3.0, 1e-5);
  EXPECT_NEAR(hit.distance, std::sqrt(16 + 1.0), 1e-5);
  EXPECT_NEAR(hit.normal.x(), 1.0, 1e-6);
  // Straight down onto the roof.
  ray.origin = Eigen::Vector3d(0.25, -1.5, 10);
  ray.direction = Eigen::Vector3d(0, 0, -1);
  hit = caster.Intersect(ray);
  ASSERT_TRUE(hit.hit);
  EXPECT_NEAR(hit.distance, 7.0, 1e-5);
  EXPECT_NEAR(hit.normal.z(), 1.0, 1e-6);
  // From inside the box the ray meets the far face, normal facing back.
  ray.origin = Eigen::Vector3d(0, 0, 1);
  ray.direction = Eigen::Vector3d(0, 1, 0);
  hit = caster.Intersect(ray);
  ASSERT_TRUE(hit.hit);
  EXPECT_NEAR(hit.position.y(), 2.0, 1e-5);
  EXPECT_NEAR(hit.normal.y(), -1.0, 1e-6);
}

// The stream queries answer as the one-ray ones, ray for ray: rays from a
// grid over a box and its floor towards three points, some through the box.
TEST(RayCaster, StreamQueriesAnswerAsOneRayQueries) {
  RayCaster caster;
  caster.AddMesh(Box({-1, -2, 0}, {1, 2, 3}));
  MeshAttributes none;
  caster.AddMesh(Square(10, -0.5, &none));
  caster.Commit();
  std::vector<Ray> rays;
  for (double x = -6; x <= 6; x += 0.37) {
    for (double y = -6; y <= 6; y += 0.41) {
      for (const Eigen::Vector3d& target :
           {Eigen::Vector3d(0, 0, 20), Eigen::Vector3d(8, 3, 9), Eigen::Vector3d(-4, -7, 0.2)}) {
        Ray r;
        r.origin = Eigen::Vector3d(x, y, -0.5);
        r.direction = (target - r.origin).normalized();
        r.t_near = 0.01;
        r.t_far = (target - r.origin).norm();
        rays.push_back(r);
        Ray down;
        down.origin = Eigen::Vector3d(x, y, 5);
        down.direction = Eigen::Vector3d(0, 0, -1);
        rays.push_back(down);
      }
    }
  }
  const int n = static_cast<int>(rays.size());
  std::unique_ptr<bool[]> occluded(new bool[n]);
  std::vector<float> distance(n);
  caster.OccludedMany(rays.data(), n, occluded.get());
  caster.HitDistances(rays.data(), n, distance.data());
  int blocked = 0, missed = 0;
  for (int i = 0; i < n; ++i) {
    ASSERT_EQ(occluded[i], caster.Occluded(rays[i])) << i;
    const RayHit hit = caster.Intersect(rays[i]);
    ASSERT_EQ(std::isfinite(distance[i]), hit.hit) << i;
    if (hit.hit) {
      EXPECT_EQ(distance[i], static_cast<float>(hit.distance)) << i;
    }
    blocked += occluded[i];
    missed += !hit.hit;
  }
  // Both answers occur: the box blocks some rays, others leave the scene.
  EXPECT_GT(blocked, n / 20);
  EXPECT_LT(blocked, n - n / 20);
  EXPECT_GT(missed, n / 20);
}

TEST(RayCaster, LargeOriginsKeepPrecision) {
  // UTM-sized coordinates: positions relative to the mesh origin stay exact.
  RayCaster caster;
  MeshAttributes attributes;
  TriangleMesh plane = Square(50, 0, &attributes);
  plane.origin = Eigen::Vector3d(500000.0, 4300000.0, 1800.0);
  caster.AddMesh(plane, attributes);
  caster.Commit();
  Ray ray;
  ray.origin = Eigen::Vector3d(500012.345, 4299990.125, 1900.0);
  const RayHit hit = caster.Intersect(ray);
  ASSERT_TRUE(hit.hit);
  EXPECT_NEAR(hit.position.x(), 500012.345, 1e-9);
  EXPECT_NEAR(hit.position.z(), 1800.0, 1e-4);
}

TEST(RayCaster, HeightGridMatchesBilinearHeights) {
  HeightGrid grid;
  grid.origin_x = -10;
  grid.origin_y = -10;
  grid.spacing = 2;
  grid.cols = grid.rows = 11;
  for (int r = 0; r < 11; ++r) {
    for (int c = 0; c < 11; ++c) grid.heights.push_back(0.3f * c - 0.2f * r + 5);
  }
  RayCaster caster;
  caster.AddHeightGrid(grid, 3);
  caster.Commit();
  EXPECT_EQ(caster.NumTriangles(), 200u);
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> u(-9.5, 9.5);
  for (int k = 0; k < 100; ++k) {
    Ray ray;
    ray.origin = Eigen::Vector3d(u(rng), u(rng), 50);
    const RayHit hit = caster.Intersect(ray);
    ASSERT_TRUE(hit.hit);
    // A planar grid: the triangles reproduce the plane exactly.
    EXPECT_NEAR(hit.position.z(), grid.HeightAt(ray.origin.x(), ray.origin.y()), 1e-4);
    EXPECT_EQ(hit.material_id, 3);
    const Eigen::Vector3f n = Eigen::Vector3f(-0.15f, 0.1f, 1).normalized();
    EXPECT_NEAR(hit.normal.dot(n), 1.0, 1e-5);
  }
}

TEST(RayCaster, PinholeRaysReprojectThroughDistortedCamera) {
  Camera camera;
  camera.model = CameraModelId::kRadial;
  camera.width = 640;
  camera.height = 480;
  camera.params = {500, 320, 240, -0.08, 0.01};
  const Rigid3 cam_from_world(
      Eigen::Quaterniond(Eigen::AngleAxisd(3.0, Eigen::Vector3d(0.1, 1, 0.2).normalized())),
      Eigen::Vector3d(1, 2, 30));
  const RayGenerator rays = PinholeRays(camera, cam_from_world);
  for (double y : {0.0, 100.5, 479.0}) {
    for (double x : {0.0, 320.25, 639.0}) {
      Ray ray;
      ASSERT_TRUE(rays(x, y, &ray));
      const Eigen::Vector3d p_cam = cam_from_world * ray.At(17.0);
      const Eigen::Vector2d px = PixelFromColmap(ImgFromCam(camera, p_cam));
      EXPECT_NEAR(px.x(), x, 1e-6);
      EXPECT_NEAR(px.y(), y, 1e-6);
      EXPECT_NEAR(ray.direction.norm(), 1.0, 1e-12);
    }
  }
}

// A deterministic RGB texture with detail at every scale (the photo must
// reproduce it, not a blur of it).
ImageU8 TestTexture(int size) {
  ImageU8 tex(size, size, 3);
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> u(0, 255);
  std::vector<int> blobs(size / 8 * size / 8 * 3);
  for (int& b : blobs) b = u(rng);
  for (int y = 0; y < size; ++y) {
    for (int x = 0; x < size; ++x) {
      uint8_t* p = tex.Pixel(x, y);
      const int b = ((y / 8) * (size / 8) + x / 8) * 3;
      p[0] = static_cast<uint8_t>(0.6 * blobs[b] + 100 * (0.5 + 0.5 * std::sin(x * 0.3)));
      p[1] = static_cast<uint8_t>(0.6 * blobs[b + 1] + 100 * (0.5 + 0.5 * std::cos(y * 0.21)));
      p[2] = static_cast<uint8_t>(0.6 * blobs[b + 2] + 100 * ((x + y) % 16 < 8));
    }
  }
  return tex;
}

Eigen::Vector3f Bilinear(const ImageU8& tex, double x, double y) {
  x = std::clamp(x, 0.0, tex.width - 1.0);
  y = std::clamp(y, 0.0, tex.height - 1.0);
  const int x0 = std::min(static_cast<int>(x), tex.width - 2);
  const int y0 = std::min(static_cast<int>(y), tex.height - 2);
  const double ax = x - x0, ay = y - y0;
  Eigen::Vector3f out;
  for (int c = 0; c < 3; ++c) {
    out[c] = static_cast<float>(
        ((1 - ay) * ((1 - ax) * tex.Pixel(x0, y0)[c] + ax * tex.Pixel(x0 + 1, y0)[c]) +
         ay * ((1 - ax) * tex.Pixel(x0, y0 + 1)[c] + ax * tex.Pixel(x0 + 1, y0 + 1)[c])) /
        255.0);
  }
  return out;
}

TEST(RenderImage, PinholePhotoOfTexturedPlaneEqualsHomographyWarp) {
  // Plane z = 0, [-s, s]^2, texture pixel (u, v) <-> world
  // (x, y) = (-s + (u + 0.5) * 2s/N, s - (v + 0.5) * 2s/N) (north up).
  const int n = 512;
  const double s = 40;
  const ImageU8 tex = TestTexture(n);
  RayCaster caster;
  MeshAttributes attributes;
  caster.AddMesh(Square(s, 0, &attributes), attributes);
  caster.Commit();

  Camera camera;
  camera.model = CameraModelId::kSimplePinhole;
  camera.width = 320;
  camera.height = 240;
  camera.params = {300, 160, 120};
  // An oblique view: camera 60 m above, tilted 20 degrees, yawed 30 degrees.
  const Eigen::Matrix3d nadir = (Eigen::Matrix3d() << 1, 0, 0, 0, -1, 0, 0, 0, -1).finished();
  const Eigen::Matrix3d world_from_cam_r =
      Eigen::AngleAxisd(RadFromDeg(30), Eigen::Vector3d::UnitZ()).toRotationMatrix() *
      Eigen::AngleAxisd(RadFromDeg(20), Eigen::Vector3d::UnitX()).toRotationMatrix() * nadir;
  const Eigen::Vector3d center(2, -3, 60);
  const Eigen::Matrix3d cam_from_world_r = world_from_cam_r.transpose();
  const Rigid3 cam_from_world(Eigen::Quaterniond(cam_from_world_r), -cam_from_world_r * center);

  const double texel = 2 * s / n;
  const PixelShader shader = [&](const Ray&, const RayHit& hit, int) -> Eigen::Vector3f {
    if (!hit.hit) return Eigen::Vector3f::Zero();
    return Bilinear(tex, hit.uv.x() * n - 0.5, (1.0 - hit.uv.y()) * n - 0.5);
  };
  const ImageU8 photo =
      RenderImage(caster, camera.width, camera.height, PinholeRays(camera, cam_from_world), shader);

  // The homography texture_from_photo: plane point X = (x, y, 0) maps to
  // K [r1 r2 t] (x, y, 1); invert it and map to texture pixels.
  Eigen::Matrix3d k;
  k << 300, 0, 160 - 0.5, 0, 300, 120 - 0.5, 0, 0, 1;  // project pixel convention
  Eigen::Matrix3d rt;
  rt.col(0) = cam_from_world_r.col(0);
  rt.col(1) = cam_from_world_r.col(1);
  rt.col(2) = cam_from_world.translation;
  Eigen::Matrix3d tex_from_plane;
  tex_from_plane << 1 / texel, 0, s / texel - 0.5, 0, -1 / texel, s / texel - 0.5, 0, 0, 1;
  const Eigen::Matrix3d tex_from_photo = tex_from_plane * (k * rt).inverse();

  double sse = 0;
  int64_t count = 0;
  for (int y = 0; y < camera.height; ++y) {
    for (int x = 0; x < camera.width; ++x) {
      const Eigen::Vector3d t = tex_from_photo * Eigen::Vector3d(x, y, 1);
      const double u = t.x() / t.z(), v = t.y() / t.z();
      if (u < 1 || v < 1 || u > n - 2 || v > n - 2) continue;  // off the plane
      const Eigen::Vector3f expected = Bilinear(tex, u, v);
      for (int c = 0; c < 3; ++c) {
        const double d = photo.Pixel(x, y)[c] - std::lround(expected[c] * 255.0f);
        sse += d * d;
      }
      count += 3;
    }
  }
  ASSERT_GT(count, camera.width * camera.height * 3 / 2);  // most of the photo sees the plane
  const double mse = sse / count;
  const double psnr = mse > 0 ? 10 * std::log10(255.0 * 255.0 / mse) : 99.0;
  // Both sides sample the same bilinear texture at the same pixel centres;
  // they differ only by Embree's float32 hit positions (about 1e-4 texels) and
  // 8-bit rounding, i.e. an RMS error well under one grey level (> 48 dB).
  // A geometric error of half a pixel on this texture gives about 20 dB, so
  // 40 dB proves sub-pixel agreement of the camera model and the ray caster.
  EXPECT_GT(psnr, 40.0) << "mse " << mse;
}

TEST(RenderImage, OrthoViewSamplesContractGrid) {
  OrthoView view;
  view.center = Eigen::Vector2d(10, 20);
  view.gsd = 0.5;
  view.width = 4;
  view.height = 2;
  const Eigen::Vector2d p = view.WorldFromPixel(0, 0);
  EXPECT_DOUBLE_EQ(p.x(), 10 - 1 + 0.25);
  EXPECT_DOUBLE_EQ(p.y(), 20 + 0.5 - 0.25);
  RayCaster caster;
  MeshAttributes attributes;
  caster.AddMesh(Square(100, 1, &attributes), attributes);
  caster.Commit();
  int64_t hits = CastImageRays(caster, 4, 2, OrthoRays(view), 1);
  EXPECT_EQ(hits, 8);
  // Rendering with several threads and supersampling gives one colour per hit material.
  const ImageU8 image = RenderImage(
      caster, 4, 2, OrthoRays(view),
      [](const Ray&, const RayHit& hit, int) {
        return hit.hit ? Eigen::Vector3f(hit.material_id == 7 ? 1.0f : 0.0f, 0.5f, 0.0f)
                       : Eigen::Vector3f::Ones();
      },
      RenderOptions{1, 3, 2, Eigen::Vector3f::Zero()});
  for (int y = 0; y < 2; ++y) {
    for (int x = 0; x < 4; ++x) EXPECT_EQ(image.Pixel(x, y)[1], 128);
  }
}

}  // namespace
}  // namespace geoalign
