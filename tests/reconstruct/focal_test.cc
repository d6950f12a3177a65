// The focal weighed between COLMAP's bundle adjustment and the EXIF's
// (reconstruct/focal.h). The profiles are bundle_adjuster's own figures on
// real reconstructions: the Brighton photos (a near-nadir flight, where COLMAP
// moved the focal 23% off the EXIF at a 1.6% rise of the reprojection error)
// and a generated orbit with 25-degree oblique photos (where holding a focal
// 2% off costs 2.4%).
#include "reconstruct/focal.h"

#include <cmath>

#include <gtest/gtest.h>

#include "reconstruct/exif.h"

namespace geoalign {
namespace {

FocalPrior Prior35mm(double f35, int width, int height) {
  ImageMetadata m;
  m.width = width;
  m.height = height;
  m.focal_length_35mm = f35;
  const auto prior = FocalPriorFromMetadata(m, FocalOptions());
  EXPECT_TRUE(prior.has_value());
  return prior.value_or(FocalPrior());
}

TEST(FocalPrior, From35mmAsColmapReadsItAndFromTheFocalPlane) {
  const FocalPrior p = Prior35mm(20.0, 4000, 2250);
  EXPECT_NEAR(p.focal_px, 20.0 / 43.266615305567875 * 5000.0, 1e-9);
  EXPECT_EQ(p.source, "exif_35mm");
  // Whole millimetres and the conventions: 2-3% at 20 mm.
  EXPECT_GT(p.sigma_px / p.focal_px, 0.02);
  EXPECT_LT(p.sigma_px / p.focal_px, 0.03);
  ImageMetadata m;
  m.width = 640;
  m.height = 480;
  m.focal_length_35mm = 30.0;
  m.focal_length_mm = 5.6;
  m.focal_plane_px_per_mm = 100.0;
  const auto exact = FocalPriorFromMetadata(m, FocalOptions());
  ASSERT_TRUE(exact);
  EXPECT_NEAR(exact->focal_px, 560.0, 1e-9);
  EXPECT_EQ(exact->source, "exif_focal_plane");
  EXPECT_LT(exact->sigma_px, 0.01 * 560.0);
  ImageMetadata none;
  none.width = 640;
  none.height = 480;
  EXPECT_FALSE(FocalPriorFromMetadata(none, FocalOptions()));
}

TEST(FocalWeighing, ANadirFlightThatDoesNotFixTheFocalTakesTheExifs) {
  // Brighton: the lens is 3.61 mm on a 6.17 mm wide sensor, 2340 px at 4000 px.
  const FocalPrior prior = Prior35mm(20.0, 4000, 2250);
  FocalProfile profile;
  profile.free_px = 2808.3;
  profile.free_cost_px = 0.560949;
  profile.held_px = 2285.714;  // measured there (COLMAP's reading of the EXIF)
  profile.held_cost_px = 0.5701;
  const FocalWeighing w = WeighFocal(profile, prior, FocalOptions());
  const double lens_px = 3.61 / 6.17 * 4000.0;
  EXPECT_LT(std::abs(w.focal_px - lens_px) / lens_px, 0.03) << w.focal_px;
  EXPECT_GT(std::abs(profile.free_px - lens_px) / lens_px, 0.15);
  EXPECT_GT(w.data_sigma_px, 5.0 * prior.sigma_px);
  EXPECT_GT(w.disagreement_sigmas, 1.0);
  EXPECT_NEAR(w.rms_rise_fraction, 0.5701 / 0.560949 - 1.0, 1e-12);
}

TEST(FocalWeighing, AnObliqueOrbitThatFixesTheFocalKeepsColmaps) {
  // The generated camera's focal is 560 px; its EXIF gives 30 mm -> 554.7 px.
  const FocalPrior prior = Prior35mm(30.0, 640, 480);
  FocalProfile profile;
  profile.free_px = 560.3;
  profile.free_cost_px = 0.353854;
  profile.held_px = 548.571;  // measured there (COLMAP's reading of the EXIF)
  profile.held_cost_px = 0.362429;
  const FocalWeighing w = WeighFocal(profile, prior, FocalOptions());
  EXPECT_LT(std::abs(w.focal_px - 560.0), std::abs(prior.focal_px - 560.0) / 2.0) << w.focal_px;
  EXPECT_LT(w.data_sigma_px, prior.sigma_px);
  EXPECT_LT(w.sigma_px, w.data_sigma_px);
}

TEST(FocalWeighing, AProfileWithNoRiseIsAllPrior) {
  const FocalPrior prior = Prior35mm(30.0, 640, 480);
  FocalProfile profile;
  profile.free_px = 590.0;
  profile.free_cost_px = 0.2;
  profile.held_px = prior.focal_px;
  profile.held_cost_px = 0.2;
  const FocalWeighing w = WeighFocal(profile, prior, FocalOptions());
  EXPECT_FALSE(std::isfinite(w.data_sigma_px));
  EXPECT_NEAR(w.focal_px, prior.focal_px, 1e-9);
  EXPECT_NEAR(w.sigma_px, prior.sigma_px, 1e-9);
}

TEST(BundleAdjusterSummary, TheLastReportIsRead) {
  const std::string log =
      "Bundle adjustment report\n------------------------\n    Residuals : 100\n"
      " Initial cost : 1.5 [px]\n   Final cost : 0.9 [px]\n  Termination : Convergence\n"
      "Bundle adjustment report\n------------------------\n    Residuals : 26748\n"
      "   Parameters : 10326\n   Iterations : 12\n         Time : 0.93 [s]\n"
      " Initial cost : 115.734 [px]\n   Final cost : 0.5701 [px]\n  Termination : Convergence\n";
  const auto s = ParseBundleAdjusterSummary(log);
  ASSERT_TRUE(s);
  EXPECT_EQ(s->num_residuals, 26748);
  EXPECT_DOUBLE_EQ(s->initial_cost_px, 115.734);
  EXPECT_DOUBLE_EQ(s->final_cost_px, 0.5701);
  EXPECT_FALSE(ParseBundleAdjusterSummary("Loading model\nElapsed time: 0.1 [minutes]\n"));
  EXPECT_FALSE(
      ParseBundleAdjusterSummary("Residuals : 0\nInitial cost : 1 [px]\n"
                                 "Final cost : 1 [px]\n"));
}

TEST(FocalOptionsTest, OutOfRangeIsInvalid) {
  std::string error;
  EXPECT_TRUE(FocalOptions().IsValid(&error));
  FocalOptions o;
  o.rms_tolerance_fraction = 0.0;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("rms_tolerance_fraction"), std::string::npos);
  o = FocalOptions();
  o.convention_sigma_fraction = std::nan("");
  EXPECT_FALSE(o.IsValid(&error));
}

}  // namespace
}  // namespace geoalign
