#include "render/true_ortho.h"

#include <cmath>
#include <cstdio>

#include <gtest/gtest.h>

#include "render/heightfield.h"
#include "synth/flight.h"
#include "synth/photo.h"
#include "synth/world.h"

namespace geoalign {
namespace {

// Grey level of an RGB(A) pixel.
double Grey(const uint8_t* p) { return 0.299 * p[0] + 0.587 * p[1] + 0.114 * p[2]; }

// Mean SSIM (grey, 8x8 blocks, standard constants) over blocks fully with data.
double BlockSsim(const ImageU8& a, const ImageU8& b) {
  const double c1 = 6.5025, c2 = 58.5225;  // (0.01*255)^2, (0.03*255)^2
  double sum = 0;
  int n = 0;
  for (int by = 0; by + 8 <= a.height; by += 8) {
    for (int bx = 0; bx + 8 <= a.width; bx += 8) {
      double ma = 0, mb = 0, va = 0, vb = 0, cov = 0;
      bool full = true;
      for (int y = by; y < by + 8; ++y) {
        for (int x = bx; x < bx + 8; ++x) full &= a.Pixel(x, y)[3] == 255;
      }
      if (!full) continue;
      for (int y = by; y < by + 8; ++y) {
        for (int x = bx; x < bx + 8; ++x) {
          ma += Grey(a.Pixel(x, y)) / 64;
          mb += Grey(b.Pixel(x, y)) / 64;
        }
      }
      for (int y = by; y < by + 8; ++y) {
        for (int x = bx; x < bx + 8; ++x) {
          const double da = Grey(a.Pixel(x, y)) - ma, db = Grey(b.Pixel(x, y)) - mb;
          va += da * da / 63;
          vb += db * db / 63;
          cov += da * db / 63;
        }
      }
      sum += ((2 * ma * mb + c1) * (2 * cov + c2)) / ((ma * ma + mb * mb + c1) * (va + vb + c2));
      ++n;
    }
  }
  return n ? sum / n : 0;
}

// The true orthophoto of a synthetic survey against the world's true albedo
// at the same GSD. Inputs are reconstruct-free: the synth truth poses, the
// synth geometry as the surface, photos rendered unlit (ambient 1, no sun,
// no vignetting or noise) so that a perfect true ortho equals the albedo and
// what remains is the orthophoto's own error: resampling, occlusion, seams.
TEST(TrueOrtho, SyntheticSurveyMatchesTheTrueAlbedo) {
  SynthWorldOptions wo;
  wo.half_extent_m = 120;
  const SynthWorld world = SynthWorld::Generate(wo, 7);
  const std::unique_ptr<RayCaster> caster = world.BuildCaster();

  SynthCameraOptions co;
  co.width = 400;
  co.height = 300;
  co.focal_px = 330;
  co.k1 = -0.04;  // distortion must be handled by the projection
  FlightOptions fo;
  fo.num_images = 12;
  fo.altitude_m = 60;
  fo.attitude_noise_deg = 2.0;
  const std::vector<FlightPose> poses = PlanFlight(fo, co, 5);
  ASSERT_GE(poses.size(), 6u);
  SynthAppearance flat;  // unlit: the photo is the albedo
  flat.ambient = 1.0f;
  flat.sun_intensity = 0.0f;
  flat.shadows = false;
  PhotoRenderOptions po;
  po.samples_per_axis = 1;
  po.vignetting = 0;
  po.noise_sigma = 0;
  std::vector<TrueOrthoPhoto> photos;
  for (size_t i = 0; i < poses.size(); ++i) {
    TrueOrthoPhoto p;
    p.pose.name = "p" + std::to_string(i);
    p.pose.camera = co.ToCamera();
    p.pose.cam_from_world = poses[i].cam_from_world;
    p.image = RenderSynthPhoto(world, *caster, p.pose.camera, p.pose.cam_from_world, flat, po, i);
    photos.push_back(std::move(p));
  }

  NadirView view;
  view.gsd = 0.3;
  const double half = 0.55 * FlightHalfExtent(poses, co, fo.center);
  view.width = view.height = static_cast<int>(2 * half / view.gsd);
  std::vector<int> best;
  TrueOrthoReport rep;
  const ImageU8 ortho = RenderTrueOrtho(*caster, photos, view, TrueOrthoOptions{}, &rep, &best);
  OrthoView ov;
  ov.width = view.width;
  ov.height = view.height;
  ov.gsd = view.gsd;
  ov.center = view.center;
  const ImageU8 truth = RenderAlbedoOrtho(world, *caster, ov, 2);

  double se = 0;
  int64_t n = 0;
  for (int y = 0; y < view.height; ++y) {
    for (int x = 0; x < view.width; ++x) {
      if (ortho.Pixel(x, y)[3] != 255) continue;
      for (int c = 0; c < 3; ++c) {
        const double d = ortho.Pixel(x, y)[c] - truth.Pixel(x, y)[c];
        se += d * d;
      }
      ++n;
    }
  }
  const double coverage = static_cast<double>(n) / (view.width * view.height);
  const double psnr = 10 * std::log10(255.0 * 255.0 / (se / (3.0 * std::max<int64_t>(1, n))));
  const double ssim = BlockSsim(ortho, truth);
  // Seams: where the best photo changes between neighbours, the step in the
  // ortho beyond the step the truth has there (grey levels).
  double seam = 0;
  int64_t seam_pairs = 0;
  for (int y = 0; y + 1 < view.height; ++y) {
    for (int x = 0; x + 1 < view.width; ++x) {
      const int b0 = best[static_cast<size_t>(y) * view.width + x];
      for (const auto& [dx, dy] : {std::pair<int, int>{1, 0}, std::pair<int, int>{0, 1}}) {
        const int b1 = best[static_cast<size_t>(y + dy) * view.width + x + dx];
        if (b0 < 0 || b1 < 0 || b0 == b1) continue;
        const double step_o = std::abs(Grey(ortho.Pixel(x, y)) - Grey(ortho.Pixel(x + dx, y + dy)));
        const double step_t = std::abs(Grey(truth.Pixel(x, y)) - Grey(truth.Pixel(x + dx, y + dy)));
        seam += step_o - step_t;
        ++seam_pairs;
      }
    }
  }
  seam /= std::max<int64_t>(1, seam_pairs);
  std::printf(
      "[ ortho ] %dx%d at %.2f m, %d photos: coverage %.3f, PSNR %.1f dB, SSIM %.3f, "
      "seam excess %.2f grey levels over %lld pairs, %.2f photos/pixel, %lld/%lld rays "
      "occluded, %.2f s\n",
      view.width, view.height, view.gsd, rep.num_photos, coverage, psnr, ssim, seam,
      static_cast<long long>(seam_pairs), rep.mean_blended,
      static_cast<long long>(rep.num_occluded), static_cast<long long>(rep.num_occlusion_rays),
      rep.render_s);
  EXPECT_GT(coverage, 0.95);
  // Thresholds: measured 35.0 dB / SSIM 0.980 / seam excess 1.0 grey level
  // (bilinear resampling of ~0.18 m photo pixels into 0.3 m ortho pixels
  // against a 2x2-supersampled truth); the limits leave ~3 dB of margin. A
  // half-pixel error in the photo projection (~0.1 m on the ground) or
  // distortion ignored (k1 moves the photo corners by several pixels) shows
  // up first as a seam step between photos, bounded at 2 grey levels.
  EXPECT_GT(psnr, 32.0);
  EXPECT_GT(ssim, 0.95);
  EXPECT_LT(seam, 2.0);
  EXPECT_GT(seam_pairs, 100);
  // No data is alpha 0, not black: a view beside the world.
  NadirView off = view;
  off.center = Eigen::Vector2d(1000, 1000);
  const ImageU8 empty = RenderTrueOrtho(*caster, photos, off, TrueOrthoOptions{});
  for (size_t i = 3; i < empty.data.size(); i += 4) ASSERT_EQ(empty.data[i], 0);
}

TEST(HeightField, RobustHeightsHolesAndOutliers) {
  // A 2 m step (a roof) on flat ground, sparse points, one wild outlier.
  PointCloud pc;
  for (int y = 0; y < 40; ++y) {
    for (int x = 0; x < 40; ++x) {
      if ((x + y) % 3 == 0) continue;  // holes to fill
      const double z = (x >= 20 && x < 30 && y >= 10 && y < 20) ? 2.0 : 0.0;
      pc.positions.emplace_back(x * 0.5 + 0.1, y * 0.5 + 0.1, z);
    }
  }
  pc.positions.emplace_back(5.1, 5.1, 40.0);
  NadirView v;
  v.center = Eigen::Vector2d(10, 10);
  v.gsd = 0.5;
  v.width = v.height = 40;
  HeightFieldReport rep;
  const HeightField f = BuildHeightField(pc, v, HeightFieldOptions{}, &rep);
  EXPECT_GE(rep.num_outlier_cells, 1);
  EXPECT_GT(rep.num_filled_cells, 0);
  auto at = [&](double x, double y) {
    const int c = static_cast<int>(std::lround((x - f.origin_x) / f.cell));
    const int r = static_cast<int>(std::lround((y - f.origin_y) / f.cell));
    EXPECT_TRUE(f.valid[f.Index(c, r)]);
    return f.z[f.Index(c, r)];
  };
  EXPECT_NEAR(at(5.1, 5.1), 0.0, 0.3);   // the outlier is gone
  EXPECT_NEAR(at(12.6, 7.6), 2.0, 0.3);  // roof
  EXPECT_NEAR(at(3.1, 15.1), 0.0, 0.3);  // ground
  const TriangleMesh m = MeshFromHeightField(f);
  EXPECT_GT(m.faces.size(), 1000u);
}

}  // namespace
}  // namespace geoalign
