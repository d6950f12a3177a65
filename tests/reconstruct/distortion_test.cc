// The radial distortion's profile (reconstruct/distortion.h): the sigma of k1
// from the rise of the reprojection error, the cameras' spread against the
// points' between two models, and the cap where the flight does not fix k1.
// The figures of the first test are bundle_adjuster's own on a generated
// 300 m grid with drifting GPS (COLMAP's k1 -0.0291, held at -0.0391:
// 0.28425 -> 0.284314 px, the cameras' spread 2.16% narrower).
#include "reconstruct/distortion.h"

#include <cmath>

#include <gtest/gtest.h>

namespace geoalign {
namespace {

TEST(DistortionProfile, SigmaFromTheRmsToleranceTimesTheSpreadPerK1) {
  DistortionProfile p;
  p.k1 = -0.0291;
  p.k1_step = -0.01;
  p.free_cost_px = 0.28425;
  p.held_cost_px = 0.284314;
  p.num_residuals = 17260;
  p.spread_change_rel = -0.0216;
  const DistortionOptions o;
  const DistortionWeighing w = WeighDistortionProfile(p, o);
  const double rise = 0.284314 / 0.28425 - 1.0;
  const double k1_sigma = 0.01 * std::sqrt(o.rms_tolerance_fraction / rise);
  EXPECT_NEAR(w.k1_sigma, k1_sigma, 1e-12);
  EXPECT_NEAR(w.spread_per_k1, 2.16, 1e-12);
  EXPECT_NEAR(w.camera_spread_sigma_rel, k1_sigma * 2.16, 1e-12);
  // About 4.6%: that flight's true k1 (-0.02) is 0.4 of its sigma away.
  EXPECT_GT(w.camera_spread_sigma_rel, 0.04);
  EXPECT_LT(w.camera_spread_sigma_rel, 0.05);
  EXPECT_FALSE(w.capped);
  // The step's sign is k1's: the same sigma stepping towards zero.
  DistortionProfile towards = p;
  towards.k1_step = -p.k1_step;
  towards.spread_change_rel = -p.spread_change_rel;
  EXPECT_NEAR(WeighDistortionProfile(towards, o).camera_spread_sigma_rel, w.camera_spread_sigma_rel,
              1e-12);
  // Four times the rise: half the sigma.
  p.held_cost_px = p.free_cost_px * (1.0 + 4 * rise);
  EXPECT_NEAR(WeighDistortionProfile(p, o).camera_spread_sigma_rel, w.camera_spread_sigma_rel / 2,
              1e-9);
}

TEST(DistortionProfile, AFlatProfileIsCappedNotInfinite) {
  DistortionProfile p;
  p.k1_step = 0.01;
  p.free_cost_px = p.held_cost_px = 0.3;  // holding k1 elsewhere costs nothing
  p.num_residuals = 10000;
  p.spread_change_rel = 0.02;
  DistortionOptions o;
  const DistortionWeighing w = WeighDistortionProfile(p, o);
  EXPECT_TRUE(w.capped);
  EXPECT_DOUBLE_EQ(w.camera_spread_sigma_rel, o.max_spread_sigma_rel);
  // A k1 that moves nothing leaves the spread known, whatever k1's sigma.
  p.spread_change_rel = 0.0;
  const DistortionWeighing still = WeighDistortionProfile(p, o);
  EXPECT_TRUE(still.capped);
  p.held_cost_px = 0.31;
  const DistortionWeighing firm = WeighDistortionProfile(p, o);
  EXPECT_FALSE(firm.capped);
  EXPECT_DOUBLE_EQ(firm.camera_spread_sigma_rel, 0.0);
}

ColmapModel Block() {
  ColmapModel m;
  Camera cam;
  cam.camera_id = 1;
  cam.model = CameraModelId::kSimpleRadial;
  cam.width = 640;
  cam.height = 480;
  cam.params = {560, 320, 240, -0.02};
  m.cameras.push_back(cam);
  uint32_t id = 1;
  for (int i = -2; i <= 2; ++i) {
    for (int j = -1; j <= 1; ++j) {
      ColmapImage im;
      im.image_id = id++;
      im.camera_id = 1;
      im.name = "img" + std::to_string(im.image_id);
      // Looking down from 3 units above, at (i, j).
      im.cam_from_world.rotation =
          Eigen::Quaterniond(Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()));
      im.cam_from_world.translation =
          -(im.cam_from_world.rotation * Eigen::Vector3d(i, j, 3.0 + 0.1 * i * j));
      m.images.push_back(im);
    }
  }
  for (int k = 0; k < 40; ++k) {
    ColmapPoint3D p;
    p.point3D_id = 100 + k;
    p.xyz = Eigen::Vector3d(0.3 * (k % 8) - 1.0, 0.4 * (k / 8) - 0.8, 0.05 * (k % 3));
    m.points.push_back(p);
  }
  return m;
}

TEST(SpreadChangeRel, CamerasSpreadOverPointsNotTheWholeSimilarity) {
  const ColmapModel a = Block();
  // A whole similarity changes nothing.
  ColmapModel b = a;
  b.Transform(Sim3(2.5, Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ())),
                   Eigen::Vector3d(10, -4, 1)));
  EXPECT_NEAR(SpreadChangeRel(a, b), 0.0, 1e-9);
  // The cameras pulled 1% towards their centroid, the points where they were.
  ColmapModel c = a;
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const auto& im : a.images) centroid += im.ProjectionCenter();
  centroid /= static_cast<double>(a.images.size());
  for (auto& im : c.images) {
    const Eigen::Vector3d center = centroid + 0.99 * (im.ProjectionCenter() - centroid);
    im.cam_from_world.translation = -(im.cam_from_world.rotation * center);
  }
  EXPECT_NEAR(SpreadChangeRel(a, c), -0.01, 1e-9);
  // Nothing to match: no change measured.
  ColmapModel none = a;
  none.points.clear();
  EXPECT_DOUBLE_EQ(SpreadChangeRel(a, none), 0.0);
}

// The points' dome between two models: a whole similarity of the second
// (and a tilt of the ground, a lean) is not a dome; a bowl of 0.02 per unit
// added along the up of the first's points is, also in a rotated and scaled
// copy (in the first's units).
TEST(DomeChangePerUnit, BowlOfThePointsNotTheirSimilarityOrLean) {
  const ColmapModel a = Block();
  ColmapModel b = a;
  const Sim3 moved(
      2.5, Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized())),
      Eigen::Vector3d(10, -4, 1));
  b.Transform(moved);
  EXPECT_NEAR(DomeChangePerUnit(a, b), 0.0, 1e-9);
  ColmapModel lean = a;
  for (auto& p : lean.points) p.xyz.z() += 0.03 * p.xyz.x() - 0.01 * p.xyz.y();
  EXPECT_NEAR(DomeChangePerUnit(a, lean), 0.0, 1e-4);  // a shear, not a similarity
  ColmapModel bowl = a;
  for (auto& p : bowl.points) p.xyz.z() += 0.02 * p.xyz.head<2>().squaredNorm();
  EXPECT_NEAR(DomeChangePerUnit(a, bowl), 0.02, 2e-3);
  bowl.Transform(moved);
  EXPECT_NEAR(DomeChangePerUnit(a, bowl), 0.02, 2e-3);
  // Fewer than ten points matched: nothing measured.
  ColmapModel none = a;
  none.points.resize(5);
  EXPECT_DOUBLE_EQ(DomeChangePerUnit(a, none), 0.0);
}

TEST(DistortionOptions, Validation) {
  DistortionOptions o;
  std::string why;
  EXPECT_TRUE(o.IsValid(&why)) << why;
  o.k1_step = 0;
  EXPECT_FALSE(o.IsValid(&why));
  o.k1_step = NAN;
  EXPECT_FALSE(o.IsValid(&why));
  o = DistortionOptions();
  o.max_spread_sigma_rel = 2;
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_NE(why.find("max_spread_sigma_rel"), std::string::npos);
}

}  // namespace
}  // namespace geoalign
