// The synthetic world, flights and photos: determinism, geometry where it was
// put, flights that look where they should, photos with texture to match.
#include "synth/world.h"

#include <cmath>

#include <gtest/gtest.h>

#include "synth/flight.h"
#include "synth/photo.h"

namespace geoalign {
namespace {

SynthWorldOptions SmallWorld() {
  SynthWorldOptions o;
  o.half_extent_m = 150;
  o.terrain_spacing_m = 2;
  return o;
}

TEST(SynthWorld, SameSeedSameWorldOtherSeedOtherWorld) {
  const SynthWorld a = SynthWorld::Generate(SmallWorld(), 5);
  const SynthWorld b = SynthWorld::Generate(SmallWorld(), 5);
  const SynthWorld c = SynthWorld::Generate(SmallWorld(), 6);
  ASSERT_EQ(a.buildings().size(), b.buildings().size());
  EXPECT_EQ(a.terrain().heights, b.terrain().heights);
  for (size_t i = 0; i < a.buildings().size(); ++i) {
    EXPECT_EQ(a.buildings()[i].center, b.buildings()[i].center);
  }
  EXPECT_NE(a.terrain().heights, c.terrain().heights);
  EXPECT_GT(a.buildings().size(), 3u);
  EXPECT_GT(a.trees().size(), 10u);
  EXPECT_NEAR(a.TerrainHeight(0, 0), 0.0, 1e-4);  // z = 0 is the ground at the origin
}

TEST(SynthWorld, RaysHitTheRoofsAndTheGroundWhereTheyAre) {
  const SynthWorld world = SynthWorld::Generate(SmallWorld(), 11);
  const auto caster = world.BuildCaster();
  int checked = 0;
  for (size_t i = 0; i < world.buildings().size(); ++i) {
    const SynthBuilding& b = world.buildings()[i];
    if (b.ridge_height > 0) continue;  // flat roofs: exact height
    Ray ray;
    ray.origin = Eigen::Vector3d(b.center.x(), b.center.y(), 500);
    const RayHit hit = caster->Intersect(ray);
    ASSERT_TRUE(hit.hit);
    bool under_tree = false;
    for (const SynthTree& t : world.trees())
      under_tree |= (t.center - b.center).norm() < t.crown_radius + 1;
    if (under_tree) continue;
    EXPECT_EQ(SynthKindOf(hit.material_id), SynthKind::kRoof);
    EXPECT_EQ(SynthIndexOf(hit.material_id), static_cast<int>(i));
    EXPECT_NEAR(hit.position.z(), b.eave_z, 1e-3);
    ++checked;
  }
  EXPECT_GT(checked, 0);
  // Changed buildings for the satellite's day.
  std::vector<int> removed;
  const auto changed = world.ChangedBuildings(2, 3, 99, &removed);
  EXPECT_EQ(removed.size(), 2u);
  EXPECT_EQ(changed.size(), world.buildings().size() - 2 + 3);
}

TEST(SynthFlight, GridIsNadirWithTheAskedOverlap) {
  FlightOptions f;
  f.num_images = 12;
  f.altitude_m = 80;
  f.front_overlap = 0.8;
  f.side_overlap = 0.6;
  f.attitude_noise_deg = 0;
  SynthCameraOptions cam;
  cam.width = 640;
  cam.height = 480;
  cam.focal_px = 560;
  const auto poses = PlanFlight(f, cam, 1);
  ASSERT_EQ(poses.size(), 12u);
  for (const FlightPose& p : poses) {
    EXPECT_NEAR(p.tilt_deg, 0.0, 1e-9);
    EXPECT_NEAR(p.center.z(), 80.0, 1e-12);
    // cam_from_world maps the centre to the camera origin.
    EXPECT_LT((p.cam_from_world * p.center).norm(), 1e-9);
  }
  // Consecutive photos of a strip are (1 - front) * footprint apart.
  const double footprint_along = 80.0 * 480 / 560;
  EXPECT_NEAR((poses[1].center - poses[0].center).norm(), 0.2 * footprint_along, 1e-9);
  EXPECT_NEAR(poses[0].grid_yaw_deg, 0.0, 1e-9);
  // Image up is north for a heading of 0: a point north of the camera is above the image centre.
  const Camera camera = cam.ToCamera();
  const Eigen::Vector2d px =
      ImgFromCam(camera, poses[0].cam_from_world * (poses[0].center + Eigen::Vector3d(0, 10, -80)));
  EXPECT_LT(px.y(), camera.PrincipalY() - 10);
  EXPECT_NEAR(px.x(), camera.PrincipalX(), 1e-6);
}

TEST(SynthFlight, OrbitAndSpiralLookAtTheCentre) {
  SynthCameraOptions cam;
  for (FlightPattern pattern : {FlightPattern::kOrbit, FlightPattern::kSpiral}) {
    FlightOptions f;
    f.pattern = pattern;
    f.num_images = 16;
    f.altitude_m = 256;
    f.altitude_end_m = 121.5;
    f.tilt_deg = 35;
    f.attitude_noise_deg = 0;
    const auto poses = PlanFlight(f, cam, 1);
    ASSERT_EQ(poses.size(), 16u);
    if (pattern == FlightPattern::kSpiral) {
      EXPECT_NEAR(poses.front().center.z(), 256.0, 1e-9);
      EXPECT_NEAR(poses.back().center.z(), 121.5, 1e-9);
    }
    const Camera camera = cam.ToCamera();
    for (const FlightPose& p : poses) {
      EXPECT_NEAR(p.tilt_deg, 35.0, 1e-6);
      const Eigen::Vector2d px = ImgFromCam(camera, p.cam_from_world * Eigen::Vector3d::Zero());
      EXPECT_NEAR(px.x(), camera.PrincipalX(), 1e-6);
      EXPECT_NEAR(px.y(), camera.PrincipalY(), 1e-6);
    }
  }
  EXPECT_EQ(FlightPatternFromName("nadir-line"), FlightPattern::kNadirLine);
  EXPECT_THROW(FlightPatternFromName("zigzag"), std::invalid_argument);
}

// Mean absolute difference of horizontally adjacent pixels (grey): texture energy.
double GradientEnergy(const ImageU8& im) {
  double sum = 0;
  for (int y = 0; y < im.height; ++y) {
    for (int x = 1; x < im.width; ++x) {
      for (int c = 0; c < 3; ++c) sum += std::abs(im.Pixel(x, y)[c] - im.Pixel(x - 1, y)[c]);
    }
  }
  return sum / (3.0 * im.height * (im.width - 1));
}

TEST(SynthPhoto, PhotosAreTexturedAndDeterministic) {
  const SynthWorld world = SynthWorld::Generate(SmallWorld(), 3);
  const auto caster = world.BuildCaster();
  SynthCameraOptions cam;
  cam.width = 160;
  cam.height = 120;
  cam.focal_px = 140;
  cam.k1 = -0.02;
  const Rigid3 pose = CamFromWorldLooking(Eigen::Vector3d(0, 0, 60), 0, 0);
  PhotoRenderOptions options;
  const ImageU8 a =
      RenderSynthPhoto(world, *caster, cam.ToCamera(), pose, SurveyDayLook(1), options, 4);
  const ImageU8 b =
      RenderSynthPhoto(world, *caster, cam.ToCamera(), pose, SurveyDayLook(1), options, 4);
  EXPECT_EQ(a.data, b.data);
  EXPECT_GT(GradientEnergy(a), 4.0);
  // The true albedo ortho: no lighting, band-limited, sampling of contract.md.
  OrthoView view;
  view.width = view.height = 100;
  view.gsd = 0.5;
  const ImageU8 ortho = RenderAlbedoOrtho(world, *caster, view, 1);
  EXPECT_GT(GradientEnergy(ortho), 2.0);
}

}  // namespace
}  // namespace geoalign
