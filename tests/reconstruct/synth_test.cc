// The synthetic `test` survey (geoalign synth, with truth.json): reconstructs
// with >= 90% of the photos, its levelled ground normal within 1 degree of the
// truth, and the GPS prior's scale within 5% with noisy GPS. And the issue-16
// case: an oblique orbit 270 m above ground sloping 6%, no GPS, levelled on
// its flight plane within 0.3 degrees of gravity.
#include <sys/wait.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <map>

#include <gtest/gtest.h>

#include "core/umeyama.h"
#include "reconstruct/colmap_model.h"
#include "reconstruct/reconstruct.h"
#include "reconstruct/workspace.h"
#include "synth/model_truth.h"
#include "test_support.h"

namespace geoalign {
namespace {
namespace fs = std::filesystem;

struct SynthRun {
  bool ok = false;
  std::string error;
  fs::path survey, workspace;
  Json truth, report;
  double time_s = 0;
};

// Generated and reconstructed once per test binary (cached on disk like the
// brighton run; the survey is seeded, so the same generator makes the same
// photos). `args` follow `geoalign synth --preset test`.
SynthRun MakeSynthRun(const std::string& name, const std::string& args) {
  {
    SynthRun r;
    const fs::path root = testing::TestTmp(name);
    r.survey = root / "survey";
    r.workspace = root / "ws";
    try {
      r.time_s = testing::CachedReconstruction(
          root, r.workspace, testing::SurveyCacheKey("test") + "\nargs: " + args,
          [&] {
            fs::remove_all(r.survey);
            const std::string cmd = std::string(GEOALIGN_BINARY) + " synth --preset test " + args +
                                    " --quiet --out '" + r.survey.string() + "' > '" +
                                    (root / "synth.log").string() + "' 2>&1";
            const int status = std::system(cmd.c_str());
            if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
              throw std::runtime_error("geoalign synth failed: see " +
                                       (root / "synth.log").string());
            }
            return testing::TimedReconstruction(r.survey / "images", r.workspace);
          },
          [&] {
            r.truth = ReadJsonFile(r.survey / "truth.json");
            r.report = ReadJsonFile(r.workspace / "reconstruct.json");
          });
      r.ok = true;
    } catch (const std::exception& e) {
      r.error = e.what();
    }
    return r;
  }
}

const SynthRun& Synth() {
  static const SynthRun run = MakeSynthRun("synth", "");
  return run;
}

const SynthRun& Orbit270() {
  static const SynthRun run = MakeSynthRun("synth_orbit270",
                                           "--flight orbit --num-images 16 --tilt-deg 25 "
                                           "--altitude 270 --altitude-noise-m 0.4 --gps none "
                                           "--slope-percent 6 --slope-azimuth-deg 60");
  return run;
}

// world_from_leveled from registered camera centres against the truth.
Sim3 WorldFromLeveled(const LeveledWorkspace& ws, const Json& truth) {
  std::map<std::string, Eigen::Vector3d> true_centers;
  for (const auto& im : truth["images"]) {
    const auto& c = im["center_world"];
    true_centers[im["name"].get<std::string>()] =
        Eigen::Vector3d(c[0].get<double>(), c[1].get<double>(), c[2].get<double>());
  }
  std::vector<Eigen::Vector3d> src, dst;
  for (const auto& im : ws.images) {
    auto it = true_centers.find(im.name);
    if (it == true_centers.end()) continue;
    src.push_back(im.cam_from_world.Inverse().translation);
    dst.push_back(it->second);
  }
  auto fit = EstimateSim3Umeyama(src, dst);
  EXPECT_TRUE(fit);
  return fit ? *fit : Sim3();
}

#define REQUIRE_SYNTH() ASSERT_TRUE(Synth().ok) << Synth().error;

TEST(ReconstructSynth, TestSurveyRegistersAtLeast90Percent) {
  REQUIRE_SYNTH();
  const int n = Synth().truth["flight"]["num_images"].get<int>();
  const int registered = Synth().report["num_registered"].get<int>();
  EXPECT_GE(registered, 0.9 * n) << registered << " of " << n;
  std::cout << "synth test: registered " << registered << "/" << n << " in " << Synth().time_s
            << " s, timings " << Synth().report["timings"].dump() << "\n";
}

TEST(ReconstructSynth, LevelledGroundNormalWithinOneDegreeOfTruth) {
  REQUIRE_SYNTH();
  const LeveledWorkspace ws = LoadLeveledWorkspace(Synth().workspace);
  const Sim3 world_from_leveled = WorldFromLeveled(ws, Synth().truth);
  const auto& p = Synth().truth["ground_plane_world"];
  Eigen::Vector3d true_normal(p[0].get<double>(), p[1].get<double>(), p[2].get<double>());
  true_normal.normalize();
  if (true_normal.z() < 0) true_normal = -true_normal;
  const Eigen::Vector3d leveled_up_in_world =
      world_from_leveled.rotation * Eigen::Vector3d::UnitZ();
  const double angle =
      DegFromRad(std::acos(std::clamp(leveled_up_in_world.dot(true_normal), -1.0, 1.0)));
  EXPECT_LT(angle, 1.0);
  const Json leveling = ReadJsonFile(Synth().workspace / "level.json")["leveling"];
  std::cout << "synth test: levelled normal is " << angle
            << " deg from the true ground normal; up from " << leveling["up_source"]
            << " (gps vertical: " << leveling["gravity"]["gps_vertical"]["reason"] << ")\n";
}

TEST(ReconstructSynth, GpsPriorScaleWithinFivePercent) {
  REQUIRE_SYNTH();
  ASSERT_EQ(Synth().truth["gps"]["mode"], "noisy");
  const Json& g = Synth().report["gps_prior"];
  ASSERT_TRUE(g.is_object());
  ASSERT_EQ(g["status"], "ok") << g.dump();
  const LeveledWorkspace ws = LoadLeveledWorkspace(Synth().workspace);
  const double true_scale = WorldFromLeveled(ws, Synth().truth).scale;
  const double scale = g["scale_m_per_unit"].get<double>();
  EXPECT_NEAR(scale / true_scale, 1.0, 0.05);
  std::cout << "synth test: gps prior scale " << scale << " vs true " << true_scale << " ("
            << 100.0 * (scale / true_scale - 1.0) << "%), rms " << g["residuals_m"]["rms"]
            << " m\n";
}

TEST(ReconstructSynth, OrbitAt270mOverSlopingGroundWithoutGpsIsLevelledWithinPointThreeDegrees) {
  ASSERT_TRUE(Orbit270().ok) << Orbit270().error;
  const LeveledWorkspace ws = LoadLeveledWorkspace(Orbit270().workspace);
  ASSERT_GE(ws.images.size(), 12u);
  const Sim3 world_from_leveled = WorldFromLeveled(ws, Orbit270().truth);
  const Eigen::Vector3d up = world_from_leveled.rotation * Eigen::Vector3d::UnitZ();
  const double tilt = DegFromRad(std::acos(std::clamp(up.z(), -1.0, 1.0)));
  const Json leveling = ReadJsonFile(Orbit270().workspace / "level.json")["leveling"];
  std::cout << "synth orbit 270 m: levelled up is " << tilt << " deg from gravity; up from "
            << leveling["up_source"] << " (sigma " << leveling["tilt_sigma_deg"]
            << " deg), ground slope " << leveling["ground_slope_deg"] << " deg\n";
  EXPECT_LT(tilt, 0.3);
  EXPECT_EQ(leveling["up_source"], "flight_plane") << leveling.dump();
  // The ground slopes about 6% (3.4 degrees; truth.json has the plane under
  // the flight): levelled on gravity, the model says so.
  const Json& p = Orbit270().truth["ground_plane_world"];
  const Eigen::Vector3d n(p[0].get<double>(), p[1].get<double>(), p[2].get<double>());
  const double true_slope = DegFromRad(std::acos(std::abs(n.normalized().z())));
  EXPECT_GT(true_slope, 2.0);
  EXPECT_NEAR(leveling["ground_slope_deg"].get<double>(), true_slope, 0.5);
  EXPECT_LT(tilt, 3.0 * leveling["tilt_sigma_deg"].get<double>());
}

// The focal (reconstruct/focal.h) on the generated photos, whose EXIF has the
// focal-plane resolution: the grid's focal ends within 0.5% of the truth
// whatever COLMAP made of it; the oblique orbit's within 1%.
TEST(ReconstructSynth, TheFocalEndsNearTheTruthOnAGridAndAnOrbit) {
  REQUIRE_SYNTH();
  ASSERT_TRUE(Orbit270().ok) << Orbit270().error;
  for (const SynthRun* run : {&Synth(), &Orbit270()}) {
    const double truth = run->truth["camera"]["params"][0].get<double>();
    const Json& f = run->report["focal"];
    ASSERT_TRUE(f.is_object());
    ASSERT_TRUE(f["final_px"].is_number()) << f.dump();
    EXPECT_EQ(f["prior"]["source"], "exif_focal_plane");
    const double tolerance = run == &Synth() ? 0.005 : 0.01;
    EXPECT_LT(std::abs(f["final_px"].get<double>() / truth - 1.0), tolerance) << f.dump();
    std::cout << "synth focal: COLMAP " << f["colmap_px"] << " -> " << f["final_px"]
              << " px (truth " << truth << "), " << f["status"] << "\n";
  }
}

// The radial distortion's hold on the cameras' spread (reconstruct/distortion.h),
// against the truth (synth/model_truth: the model's cameras fitted to the true
// centres, its points to the same points triangulated with the true cameras;
// the two scales' ratio is the cameras' spread error), which must lie within three of the
// claimed sigmas; the grid's claim must be a measurement (not the cap), the
// oblique orbit's (whose obliques fix k1) under 1%.
TEST(ReconstructSynth, TheCamerasSpreadOverTheGroundIsWithinItsSigma) {
  REQUIRE_SYNTH();
  ASSERT_TRUE(Orbit270().ok) << Orbit270().error;
  for (const SynthRun* run : {&Synth(), &Orbit270()}) {
    const Json& d = run->report["distortion"];
    ASSERT_TRUE(d.is_object());
    ASSERT_EQ(d["status"], "measured") << d.dump();
    const double sigma = d["camera_spread_sigma_rel"].get<double>();
    EXPECT_GT(sigma, 0.0);
    EXPECT_FALSE(d["capped"].get<bool>()) << d.dump();
    if (run == &Orbit270()) {
      EXPECT_LT(sigma, 0.01) << d.dump();
    }
    const ModelAgainstTruth t =
        CompareModelWithTruth(ReadColmapModel(run->workspace / "model"), run->truth);
    EXPECT_GE(t.num_points, 500);
    const double gap = t.spread_error_rel;
    std::cout << "synth spread: cameras over ground " << 100 * gap << "%, claimed sigma "
              << 100 * sigma << "% (k1 " << d["k1"] << " +- " << d["k1_sigma"] << ", truth "
              << run->truth["camera"]["params"].back() << "); points fit the truth to "
              << t.point_rms_m << " m RMS\n";
    EXPECT_LT(std::abs(gap), 3 * sigma) << d.dump();
  }
}

// A bundle_adjuster that fails leaves COLMAP's own model, with a warning.
TEST(ReconstructSynth, AFailedFocalWeighingKeepsColmapsModel) {
  REQUIRE_SYNTH();
  const fs::path root = testing::FreshTmp("focal_ba_fails");
  const fs::path colmap = testing::FindOnPath("colmap");
  const fs::path fake = root / "colmap";
  std::ofstream(fake) << "#!/bin/sh\nif [ \"$1\" = bundle_adjuster ]; then echo broken >&2; "
                         "exit 1; fi\nexec '"
                      << colmap.string() << "' \"$@\"\n";
  fs::permissions(fake, fs::perms::owner_all);
  ReconstructOptions o;
  o.colmap_executable = fake.string();
  const ReconstructReport r = RunReconstruction(o, Synth().survey / "images", root / "ws");
  ASSERT_TRUE(r.ok()) << r.reason;
  EXPECT_EQ(r.focal.status, "not_checked");
  EXPECT_NE(r.focal.reason.find("not weighed"), std::string::npos) << r.focal.reason;
  bool warned = false;
  for (const auto& w : r.warnings) warned = warned || w.find("not weighed") != std::string::npos;
  EXPECT_TRUE(warned);
  const ColmapModel model = ReadColmapModel(root / "ws" / "model");
  ASSERT_EQ(model.cameras.size(), 1u);
  EXPECT_NEAR(model.cameras[0].params[0], r.focal.colmap_px, 1e-9);
  // The distortion's profile fails the same way: unmeasured, said so.
  EXPECT_EQ(r.distortion.status, "not_checked");
  EXPECT_NE(r.distortion.reason.find("not measured"), std::string::npos) << r.distortion.reason;
}

}  // namespace
}  // namespace geoalign
