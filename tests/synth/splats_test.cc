// The generated world as splats (synth/splats.h): one flat Gaussian per grid
// cell on the surface seen from above, lying on the ground where the ground
// is what a vertical ray meets, coloured in range.
#include "synth/splats.h"

#include <cmath>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "core/sh_basis.h"
#include "synth/photo.h"

namespace geoalign {
namespace {

TEST(SynthWorldSplats, FlatGaussiansOnTheSurfaceSeenFromAbove) {
  SynthWorldOptions wo;
  wo.half_extent_m = 80;
  const SynthWorld world = SynthWorld::Generate(wo, 4);
  const auto caster = world.BuildCaster();
  SynthSplatOptions o;
  o.half_extent_m = 50;
  o.spacing_m = 1.0;
  const GaussianSplats s = SynthWorldSplats(world, *caster, SurveyDayLook(4), o);
  ASSERT_EQ(s.size(), 100u * 100u) << "every cell of the area meets the world";
  ASSERT_EQ(s.sh_degree, 0);
  int on_ground = 0, level = 0;
  for (size_t i = 0; i < s.size(); ++i) {
    const Eigen::Vector3d p = s.origin + Eigen::Vector3d(s.positions[3 * i], s.positions[3 * i + 1],
                                                         s.positions[3 * i + 2]);
    EXPECT_LE(std::abs(p.x()), 50.0);
    EXPECT_LE(std::abs(p.y()), 50.0);
    const double ground = world.TerrainHeight(p.x(), p.y());
    // The ray caster meets the triangulated terrain, HeightAt interpolates it (a few cm apart);
    // ponds lie a little below the ground around them.
    EXPECT_GE(p.z(), ground - 0.5) << "nothing below the terrain";
    on_ground += std::abs(p.z() - ground) < 0.1;
    for (int c = 0; c < 3; ++c) {
      const double rgb = 0.5 + sh_basis::kC0 * s.sh[3 * i + c];
      EXPECT_GE(rgb, -1e-4);
      EXPECT_LE(rgb, 1.0 + 1e-4);
    }
    // Flat: the third axis is the thin one, and along the surface's normal (mostly up here).
    EXPECT_LT(s.log_scales[3 * i + 2], s.log_scales[3 * i] - 2.0);
    const Eigen::Quaterniond q(s.rotations[4 * i], s.rotations[4 * i + 1], s.rotations[4 * i + 2],
                               s.rotations[4 * i + 3]);
    level += (q.normalized() * Eigen::Vector3d::UnitZ()).z() > 0.9;
  }
  EXPECT_GT(on_ground, static_cast<int>(s.size()) / 2) << "most of the area is open ground";
  EXPECT_LT(on_ground, static_cast<int>(s.size())) << "buildings and trees stand above it";
  EXPECT_GT(level, static_cast<int>(s.size()) / 2);
}

}  // namespace
}  // namespace geoalign
