// The cameras' spread read from their leans: a block whose model spreads its
// cameras d too wide (or narrow) and points each at the ground its true
// camera saw gives d back within its sigma; obliques, too few photos and a
// photo that leans far from the rest are handled; a mount's lean in the
// camera's frame on a serpentine grid is fitted, not read as spread.
#include "georef/nadir_spread.h"

#include <algorithm>
#include <cmath>
#include <random>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "georef/georef.h"
#include "tests/georef/synthetic_georef.h"

namespace geoalign {
namespace {

constexpr double kRadPerDeg = M_PI / 180.0;

struct Block {
  int cols = 5, rows = 3;
  double spacing = 60.0, height = 300.0, spread_error = -0.015;
  double lean_noise_deg = 0.5;                // per axis, the true cameras' scatter about nadir
  Eigen::Vector2d world_lean_deg{0.3, -0.2};  // all photos, levelled frame
  double mount_pitch_deg = 0.0;               // in the camera frame (along the image's up)
  bool serpentine = false;                    // rows flown in alternating directions
  double oblique_deg = 0.0;                   // every photo tilted this far towards the centre
  double gimbal_noise_deg = -1.0;  // >= 0: each photo's gimbal record, this noisy per axis
  unsigned seed = 7;
};

// The attitude of a camera looking along `axis` with its image right as near
// `right` as that allows.
Eigen::Matrix3d AttitudeOf(const Eigen::Vector3d& axis, const Eigen::Vector3d& right) {
  Eigen::Matrix3d world_from_cam;
  world_from_cam.col(2) = axis.normalized();
  world_from_cam.col(0) =
      (right - right.dot(world_from_cam.col(2)) * world_from_cam.col(2)).normalized();
  world_from_cam.col(1) = world_from_cam.col(2).cross(world_from_cam.col(0));
  return world_from_cam;
}

// Gravity's up in the frame of a camera with that attitude, turned by small
// angles about the camera's x and y.
Eigen::Vector3d UpInCamera(const Eigen::Matrix3d& world_from_cam, double ax, double ay) {
  return Eigen::AngleAxisd(ax, Eigen::Vector3d::UnitX()) *
         (Eigen::AngleAxisd(ay, Eigen::Vector3d::UnitY()) *
          (world_from_cam.transpose() * Eigen::Vector3d::UnitZ()));
}

// The model's photos: at c + (1 + d)(P - c), each looking at the ground point
// its true camera's principal ray met.
std::vector<LeaningCamera> MakeBlock(const Block& b) {
  std::mt19937 rng(b.seed);
  std::normal_distribution<double> noise(0.0, b.lean_noise_deg * kRadPerDeg);
  std::vector<LeaningCamera> out;
  const Eigen::Vector2d center(0.5 * (b.cols - 1) * b.spacing, 0.5 * (b.rows - 1) * b.spacing);
  for (int r = 0; r < b.rows; ++r) {
    for (int c = 0; c < b.cols; ++c) {
      const Eigen::Vector2d p(c * b.spacing, r * b.spacing);
      const double heading = b.serpentine && r % 2 == 1 ? M_PI : 0.0;
      const Eigen::Vector2d up(std::sin(heading), std::cos(heading));  // image top, on the ground
      const Eigen::Vector2d right(up.y(), -up.x());
      Eigen::Vector2d lean = b.world_lean_deg * kRadPerDeg +
                             Eigen::Vector2d(noise(rng), noise(rng)) +
                             b.mount_pitch_deg * kRadPerDeg * up;
      if (b.oblique_deg > 0 && (p - center).norm() > 1e-9)
        lean += std::tan(b.oblique_deg * kRadPerDeg) * -(p - center).normalized();
      const Eigen::Vector2d ground = p + b.height * lean;  // tan(lean) ~ lean as a vector
      LeaningCamera cam;
      const Eigen::Vector2d model_xy = center + (1.0 + b.spread_error) * (p - center);
      cam.center_leveled = Eigen::Vector3d(model_xy.x(), model_xy.y(), b.height);
      const Eigen::Vector3d right3(right.x(), right.y(), 0.0);
      cam.leveled_from_camera =
          AttitudeOf(Eigen::Vector3d(ground.x(), ground.y(), 0.0) - cam.center_leveled, right3);
      if (b.gimbal_noise_deg >= 0) {
        std::normal_distribution<double> record(0.0, b.gimbal_noise_deg * kRadPerDeg + 1e-12);
        const Eigen::Vector3d true_axis =
            Eigen::Vector3d(ground.x() - p.x(), ground.y() - p.y(), -b.height);
        cam.gimbal_up_in_camera =
            UpInCamera(AttitudeOf(true_axis, right3), record(rng), record(rng));
      }
      out.push_back(cam);
    }
  }
  return out;
}

TEST(NadirSpread, TheLeansGiveTheSpreadWithinItsSigma) {
  Block b;
  int within = 0;
  double sigma_sum = 0.0;
  const int trials = 40;
  for (int t = 0; t < trials; ++t) {
    b.seed = 100 + static_cast<unsigned>(t);
    const NadirSpreadReport r = MeasureSpreadFromLeans(MakeBlock(b), 0.0, NadirSpreadOptions{});
    ASSERT_EQ(r.status, "ok") << r.reason;
    EXPECT_EQ(r.num_nadir, 15);
    EXPECT_FALSE(r.camera_frame_lean);  // one heading
    within += std::abs(r.spread_rel - b.spread_error) <= 2.0 * r.spread_sigma_rel;
    sigma_sum += r.spread_sigma_rel;
    EXPECT_NEAR(r.lean_sigma_deg, b.lean_noise_deg, 0.3);
  }
  // About 95% within 2 sigma (the sigma is estimated: a little lower).
  EXPECT_GE(within, 33);
  // 0.5 degrees per photo over 15 photos 60 m apart at 300 m: about 0.6%.
  EXPECT_GT(sigma_sum / trials, 0.003);
  EXPECT_LT(sigma_sum / trials, 0.01);
}

TEST(NadirSpread, ExactLeansGiveTheSpreadAtTheFloorsSigma) {
  Block b;
  b.lean_noise_deg = 0.0;
  const NadirSpreadReport r = MeasureSpreadFromLeans(MakeBlock(b), 0.0, NadirSpreadOptions{});
  ASSERT_EQ(r.status, "ok") << r.reason;
  EXPECT_NEAR(r.spread_rel, b.spread_error, 2e-4);
  EXPECT_DOUBLE_EQ(r.lean_sigma_deg, NadirSpreadOptions{}.min_lean_sigma_deg);
  EXPECT_GT(r.spread_sigma_rel, 0.0);
  // Twice the height: the same leans say half as much.
  b.height = 600.0;
  const NadirSpreadReport high = MeasureSpreadFromLeans(MakeBlock(b), 0.0, NadirSpreadOptions{});
  EXPECT_NEAR(high.spread_sigma_rel, 2.0 * r.spread_sigma_rel, 0.05 * r.spread_sigma_rel);
  // The ground's height counts: photos 300 m over ground at Z = 100 are 200 m up.
  b.height = 300.0;
  const NadirSpreadReport wrong_ground =
      MeasureSpreadFromLeans(MakeBlock(b), 100.0, NadirSpreadOptions{});
  ASSERT_EQ(wrong_ground.status, "ok");
  EXPECT_NEAR(wrong_ground.spread_rel, b.spread_error * 200.0 / 300.0, 2e-4);
}

TEST(NadirSpread, AMountsLeanOnASerpentineGridIsNotASpread) {
  Block b;
  b.serpentine = true;
  b.mount_pitch_deg = 2.0;
  b.lean_noise_deg = 0.2;
  const NadirSpreadReport r = MeasureSpreadFromLeans(MakeBlock(b), 0.0, NadirSpreadOptions{});
  ASSERT_EQ(r.status, "ok") << r.reason;
  EXPECT_TRUE(r.camera_frame_lean);
  EXPECT_LT(std::abs(r.spread_rel - b.spread_error), 2.5 * r.spread_sigma_rel);
  EXPECT_LT(r.lean_sigma_deg, 0.4);  // the 2 degrees are fitted, not scatter
  // Without the camera-frame term the mount's lean is all scatter.
  NadirSpreadOptions no_frame;
  no_frame.min_heading_spread = 1.0;
  b.serpentine = true;
  Block one_way = b;
  one_way.serpentine = false;  // one heading: the mount's lean is a world lean
  const NadirSpreadReport same = MeasureSpreadFromLeans(MakeBlock(one_way), 0.0, no_frame);
  ASSERT_EQ(same.status, "ok");
  EXPECT_FALSE(same.camera_frame_lean);
  EXPECT_LT(std::abs(same.spread_rel - b.spread_error), 2.5 * same.spread_sigma_rel);
}

TEST(NadirSpread, ObliquesTooFewPhotosAndAStrayLean) {
  Block orbit;
  orbit.oblique_deg = 30.0;
  const NadirSpreadReport r = MeasureSpreadFromLeans(MakeBlock(orbit), 0.0, NadirSpreadOptions{});
  EXPECT_EQ(r.status, "unused");
  EXPECT_NE(r.reason.find("nadir"), std::string::npos) << r.reason;
  EXPECT_GT(r.median_off_nadir_deg, 25.0);

  Block small;
  small.cols = 3;
  small.rows = 2;
  EXPECT_EQ(MeasureSpreadFromLeans(MakeBlock(small), 0.0, NadirSpreadOptions{}).status, "unused");

  Block b;
  b.lean_noise_deg = 0.3;
  std::vector<LeaningCamera> cams = MakeBlock(b);
  const NadirSpreadReport clean = MeasureSpreadFromLeans(cams, 0.0, NadirSpreadOptions{});
  // One photo taken in a turn, 6 degrees off.
  LeaningCamera& stray = cams[7];
  stray.leveled_from_camera =
      Eigen::AngleAxisd(6.0 * kRadPerDeg, Eigen::Vector3d::UnitX()) * stray.leveled_from_camera;
  const NadirSpreadReport with_stray = MeasureSpreadFromLeans(cams, 0.0, NadirSpreadOptions{});
  ASSERT_EQ(with_stray.status, "ok");
  EXPECT_EQ(with_stray.num_used, 14);
  EXPECT_LT(std::abs(with_stray.spread_rel - b.spread_error), 3.0 * with_stray.spread_sigma_rel);
  EXPECT_NEAR(with_stray.lean_sigma_deg, clean.lean_sigma_deg, 0.15);

  NadirSpreadOptions off;
  off.enabled = false;
  EXPECT_EQ(MeasureSpreadFromLeans(cams, 0.0, off).status, "unused");
}

// A gimbal that holds nadir to 1 degree but records its attitude to 0.1: the
// leans from the record are three times sharper than those from nadir.
TEST(NadirSpread, TheGimbalsRecordSharpensTheLeans) {
  Block b;
  b.lean_noise_deg = 1.0;
  b.gimbal_noise_deg = 0.1;
  const std::vector<LeaningCamera> cams = MakeBlock(b);
  const NadirSpreadReport g = MeasureSpreadFromLeans(cams, 0.0, NadirSpreadOptions{});
  ASSERT_EQ(g.status, "ok") << g.reason;
  EXPECT_EQ(g.reference, "gimbal");
  EXPECT_LT(g.lean_sigma_deg, 0.2);
  EXPECT_LT(std::abs(g.spread_rel - b.spread_error), 3.0 * g.spread_sigma_rel);
  std::vector<LeaningCamera> no_record = cams;
  no_record[3].gimbal_up_in_camera.reset();  // one photo without: nadir for all
  const NadirSpreadReport n = MeasureSpreadFromLeans(no_record, 0.0, NadirSpreadOptions{});
  ASSERT_EQ(n.status, "ok") << n.reason;
  EXPECT_EQ(n.reference, "nadir");
  EXPECT_GT(n.lean_sigma_deg, 0.6);
  EXPECT_GT(n.spread_sigma_rel, 3.0 * g.spread_sigma_rel);
  // An exact record gives the spread exactly, whatever the hold.
  b.gimbal_noise_deg = 0.0;
  const NadirSpreadReport exact = MeasureSpreadFromLeans(MakeBlock(b), 0.0, NadirSpreadOptions{});
  EXPECT_NEAR(exact.spread_rel, b.spread_error, 2e-4);
}

TEST(NadirSpread, OptionsAndJson) {
  std::string why;
  EXPECT_TRUE(NadirSpreadOptions{}.IsValid(&why)) << why;
  NadirSpreadOptions o;
  o.max_off_nadir_deg = 0;
  EXPECT_FALSE(o.IsValid(&why));
  o = NadirSpreadOptions{};
  o.min_cameras = 2;
  EXPECT_FALSE(o.IsValid(&why));
  o = NadirSpreadOptions{};
  o.min_lean_sigma_deg = -1;
  EXPECT_FALSE(o.IsValid(&why));
  GeorefOptions g;
  g.nadir_spread.outlier_sigmas = 1.0;
  EXPECT_FALSE(g.IsValid(&why));
  EXPECT_NE(why.find("nadir_spread"), std::string::npos) << why;

  const NadirSpreadReport r = MeasureSpreadFromLeans(MakeBlock(Block{}), 0.0, NadirSpreadOptions{});
  const NadirSpreadReport back = NadirSpreadReportFromJson(JsonFromNadirSpreadReport(r));
  EXPECT_EQ(back.status, r.status);
  EXPECT_EQ(back.reference, r.reference);
  EXPECT_EQ(back.num_used, r.num_used);
  EXPECT_DOUBLE_EQ(back.spread_rel, r.spread_rel);
  EXPECT_DOUBLE_EQ(back.spread_sigma_rel, r.spread_sigma_rel);
  EXPECT_DOUBLE_EQ(back.lean_sigma_deg, r.lean_sigma_deg);
  EXPECT_TRUE(back.center_leveled.isApprox(r.center_leveled));
}

// georef weighs the leans' measurement with the lens profile's prior, takes
// the weighed error out and keeps it in georef.json.
TEST(NadirSpread, GeorefWeighsTheLeansWithThePrior) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::path(GEOALIGN_TEST_TMP_DIR) / "nadir_spread_georef";
  fs::remove_all(dir);
  const testing_georef::SyntheticGeoref s = testing_georef::MakeSyntheticGeoref(dir);
  GeorefInputs in = testing_georef::InputsOf(s);
  in.camera_spread_sigma_rel = 0.04;
  Block b;
  b.lean_noise_deg = 0.3;
  // The block in the synthetic model's leveled units (a tenth of its metres).
  for (LeaningCamera c : MakeBlock(b)) {
    c.center_leveled /= 10.0;
    in.cameras_leveled.push_back(c);
  }
  const auto satellite = GeoRaster::Open(s.satellite_tif);
  const GeorefResult g = ComputeGeoref(in, *satellite, GeorefOptions{});
  ASSERT_EQ(g.nadir_spread.status, "ok") << g.nadir_spread.reason;
  const GeorefUncertainty& u = g.uncertainty;
  ASSERT_TRUE(u.camera_spread_nadir_rel.has_value());
  EXPECT_DOUBLE_EQ(*u.camera_spread_nadir_rel, g.nadir_spread.spread_rel);
  const double wp = 1.0 / (0.04 * 0.04);
  const double wn = 1.0 / (u.camera_spread_nadir_sigma_rel * u.camera_spread_nadir_sigma_rel);
  EXPECT_NEAR(u.camera_spread_correction_rel, wn * *u.camera_spread_nadir_rel / (wp + wn), 1e-12);
  EXPECT_NEAR(u.camera_spread_sigma_rel, 1.0 / std::sqrt(wp + wn), 1e-12);
  EXPECT_LT(std::abs(u.camera_spread_correction_rel - b.spread_error),
            3.0 * u.camera_spread_sigma_rel);
  const fs::path path = dir / "georef.json";
  WriteGeorefJson(path.string(), g);
  const GeorefResult back = ReadGeorefJson(path.string());
  ASSERT_TRUE(back.uncertainty.camera_spread_nadir_rel.has_value());
  EXPECT_DOUBLE_EQ(*back.uncertainty.camera_spread_nadir_rel, *u.camera_spread_nadir_rel);
  EXPECT_EQ(back.nadir_spread.num_used, g.nadir_spread.num_used);
  EXPECT_TRUE(std::none_of(g.warnings.begin(), g.warnings.end(), [](const std::string& w) {
    return w.find("leans") != std::string::npos;
  }));
  // A prior that the leans contradict beyond 3 sigma: said, with both sigmas.
  GeorefInputs tight = in;
  tight.camera_spread_sigma_rel = 0.001;
  const GeorefResult warned = ComputeGeoref(tight, *satellite, GeorefOptions{});
  EXPECT_TRUE(std::any_of(warned.warnings.begin(), warned.warnings.end(), [](const std::string& w) {
    return w.find("the photos' leans put the cameras' spread") != std::string::npos &&
           w.find("lens profile's 0.10%") != std::string::npos;
  })) << testing::PrintToString(warned.warnings);
  // Switched off: the prior alone.
  GeorefOptions off;
  off.nadir_spread.enabled = false;
  const GeorefResult none = ComputeGeoref(in, *satellite, off);
  EXPECT_FALSE(none.uncertainty.camera_spread_nadir_rel.has_value());
  EXPECT_DOUBLE_EQ(none.uncertainty.camera_spread_sigma_rel, 0.04);
}

}  // namespace
}  // namespace geoalign
