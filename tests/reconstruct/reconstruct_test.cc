// RunReconstruction: bad input, COLMAP failures, and the real brighton flight
// (reconstructed once per test binary, see test_support.h).
#include "reconstruct/reconstruct.h"

#include <cmath>
#include <cstdio>
#include <fstream>

#include <gtest/gtest.h>

#include "core/error.h"
#include "reconstruct/colmap_model.h"
#include "reconstruct/exif_write.h"
#include "reconstruct/workspace.h"
#include "test_support.h"

namespace geoalign {
namespace {
namespace fs = std::filesystem;
using testing::Brighton;
using testing::FakeJpeg;
using testing::WriteBytes;

// Runs and returns the error (code and message); fails when there is none.
Error ExpectError(const ReconstructOptions& o, const fs::path& images, const fs::path& ws) {
  try {
    RunReconstruction(o, images, ws);
  } catch (const Error& e) {
    return e;
  }
  ADD_FAILURE() << "no error for " << images;
  return Error(ExitCode::kOk, "");
}

void ExpectMentions(const Error& e, const std::string& what) {
  EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
}

TEST(ReconstructBadInput, MissingOrEmptyFolder) {
  const fs::path root = testing::FreshTmp("bad_empty");
  Error e = ExpectError({}, root / "no such", root / "ws");
  EXPECT_EQ(e.code(), ExitCode::kBadInput);
  ExpectMentions(e, (root / "no such").string());
  fs::create_directories(root / "empty dir");
  e = ExpectError({}, root / "empty dir", root / "ws");
  EXPECT_EQ(e.code(), ExitCode::kBadInput);
  ExpectMentions(e, "empty dir");
  ExpectMentions(e, "no files");
}

TEST(ReconstructBadInput, OnlyNonImagesNamesThem) {
  const fs::path root = testing::FreshTmp("bad_nonimages");
  fs::create_directories(root / "in");
  WriteBytes(root / "in" / "notes.txt", "x");
  WriteBytes(root / "in" / "broken.jpg", "not a jpeg at all");
  const Error e = ExpectError({}, root / "in", root / "ws");
  EXPECT_EQ(e.code(), ExitCode::kBadInput);
  ExpectMentions(e, "no usable photos");
  ExpectMentions(e, "notes.txt");
  ExpectMentions(e, "broken.jpg");
}

TEST(ReconstructBadInput, FewerThanThreeUsablePhotos) {
  const fs::path root = testing::FreshTmp("bad_two");
  fs::create_directories(root / "in");
  WriteBytes(root / "in" / "a.jpg", FakeJpeg(64, 48));
  WriteBytes(root / "in" / "b.jpg", FakeJpeg(64, 48));
  WriteBytes(root / "in" / "c.jpg", FakeJpeg(64, 48, false));  // truncated
  const Error e = ExpectError({}, root / "in", root / "ws");
  EXPECT_EQ(e.code(), ExitCode::kBadInput);
  ExpectMentions(e, "only 2 usable");
  ExpectMentions(e, "c.jpg: truncated");
}

TEST(ReconstructBadInput, MixedSizesAreAnErrorWhenAskedNamingAFile) {
  const fs::path root = testing::FreshTmp("bad_sizes");
  fs::create_directories(root / "in");
  for (const char* n : {"a.jpg", "b.jpg", "c.jpg"}) WriteBytes(root / "in" / n, FakeJpeg(64, 48));
  WriteBytes(root / "in" / "odd.jpg", FakeJpeg(48, 64));
  ReconstructOptions o;
  o.mixed_sizes = MixedSizes::kError;
  const Error e = ExpectError(o, root / "in", root / "ws");
  EXPECT_EQ(e.code(), ExitCode::kBadInput);
  ExpectMentions(e, "different sizes");
  ExpectMentions(e, "48x64 (1, e.g. odd.jpg)");
}

TEST(ReconstructBadInput, InvalidOptionsAreUsageErrors) {
  ReconstructOptions o;
  o.camera_model = "FISHEYE_XYZ";
  const fs::path root = testing::FreshTmp("bad_options");
  const Error e = ExpectError(o, root, root / "ws");
  EXPECT_EQ(e.code(), ExitCode::kUsage);
  std::string error;
  o = ReconstructOptions();
  EXPECT_TRUE(o.IsValid(&error)) << error;
  o.max_num_features = 0;
  EXPECT_FALSE(o.IsValid(&error));
}

// The report is returned and written (reconstruct.json, with status and
// reason) also when the reconstruction fails; the caller maps it to an exit code.
TEST(ReconstructReportOnFailure, WrittenWithStatusAndReason) {
  const fs::path root = testing::FreshTmp("report_on_failure");
  fs::create_directories(root / "empty dir");
  const ReconstructReport r = ReconstructWorkspace({}, root / "empty dir", root / "ws");
  EXPECT_EQ(r.status, ReconstructStatus::kBadInput);
  EXPECT_EQ(ExitCodeOf(r.status), ExitCode::kBadInput);
  EXPECT_NE(r.reason.find("no files"), std::string::npos) << r.reason;
  const Json j = ReadJsonFile(root / "ws" / "reconstruct.json");
  EXPECT_EQ(j["status"], "bad_input");
  EXPECT_EQ(j["reason"], r.reason);
  EXPECT_EQ(j["num_files"], 0);
  EXPECT_TRUE(j.contains("options"));
  EXPECT_FALSE(fs::exists(root / "ws" / "level.json"));
  try {
    ThrowIfFailed(r);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kBadInput);
    EXPECT_EQ(std::string(e.what()), r.reason);
  }
  // COLMAP failing: "failed" (exit 4), the stages so far in the report.
  fs::create_directories(root / "in");
  for (const char* n : {"a.jpg", "b.jpg", "c.jpg"}) WriteBytes(root / "in" / n, FakeJpeg(64, 48));
  const fs::path fake = root / "fake colmap";
  std::ofstream(fake) << "#!/bin/sh\necho \"F1213 boom: $1\" >&2\nexit 3\n";
  fs::permissions(fake, fs::perms::owner_all);
  ReconstructOptions o;
  o.colmap_executable = fake.string();
  const ReconstructReport f = ReconstructWorkspace(o, root / "in", root / "ws");
  EXPECT_EQ(f.status, ReconstructStatus::kFailed);
  EXPECT_EQ(ExitCodeOf(f.status), ExitCode::kNoAnswer);
  const Json k = ReadJsonFile(root / "ws" / "reconstruct.json");
  EXPECT_EQ(k["status"], "failed");
  EXPECT_NE(k["reason"].get<std::string>().find("boom"), std::string::npos) << k.dump();
  EXPECT_EQ(k["num_images_used"], 3);
}

TEST(ReconstructColmap, FailureIsNoAnswerWithTheLogTail) {
  const fs::path root = testing::FreshTmp("colmap_fails");
  fs::create_directories(root / "in");
  for (const char* n : {"a.jpg", "b.jpg", "c.jpg"}) WriteBytes(root / "in" / n, FakeJpeg(64, 48));
  // A stand-in for colmap that prints and fails.
  const fs::path fake = root / "fake colmap";
  std::ofstream(fake)
      << "#!/bin/sh\necho \"Processed file [1/3]\"\necho \"F1213 boom: $1\" >&2\nexit 3\n";
  fs::permissions(fake, fs::perms::owner_all);
  ReconstructOptions o;
  o.colmap_executable = fake.string();
  std::vector<ProgressEvent> events;
  try {
    RunReconstruction(o, root / "in", root / "ws",
                      [&](const ProgressEvent& e) { events.push_back(e); });
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kNoAnswer);
    ExpectMentions(e, "extract failed (exit code 3)");
    ExpectMentions(e, "boom: feature_extractor");
    ExpectMentions(e, "extract.log");
  }
  // The log holds the child's output; progress came through.
  EXPECT_NE(ReadFileToString(root / "ws" / "logs" / "extract.log").find("boom"), std::string::npos);
  bool saw = false;
  for (const auto& e : events) saw |= e.stage == "extract" && e.done == 1 && e.total == 3;
  EXPECT_TRUE(saw);
  // No COLMAP at all: bad input naming the program.
  o.colmap_executable = (root / "no-such-colmap").string();
  const Error e = ExpectError(o, root / "in", root / "ws");
  EXPECT_EQ(e.code(), ExitCode::kBadInput);
  ExpectMentions(e, "no-such-colmap");
}

TEST(ReconstructColmap, ProgressLinesParse) {
  auto p = ParseColmapProgressLine("Processed file [15/18]");
  ASSERT_TRUE(p);
  EXPECT_EQ(p->done, 15);
  EXPECT_EQ(p->total, 18);
  p = ParseColmapProgressLine("Matching block [2/3, 1/3] in 4.1s");
  ASSERT_TRUE(p);
  EXPECT_EQ(p->done, 4);
  EXPECT_EQ(p->total, 9);
  p = ParseColmapProgressLine("Matching image [7/300] in 1.2s");
  ASSERT_TRUE(p);
  EXPECT_EQ(p->done, 7);
  p = ParseColmapProgressLine("Registering image #8 (3)");
  ASSERT_TRUE(p);
  EXPECT_EQ(p->done, 3);
  EXPECT_EQ(p->total, 0);
  EXPECT_FALSE(ParseColmapProgressLine("Bundle adjustment report"));
}

TEST(ReconstructOptionsTest, MatcherByDatasetSize) {
  ReconstructOptions o;
  EXPECT_EQ(o.ResolveMatcher(18, 18), MatcherType::kExhaustive);
  EXPECT_EQ(o.ResolveMatcher(30, 0), MatcherType::kExhaustive);
  EXPECT_EQ(o.ResolveMatcher(300, 300), MatcherType::kSpatial);
  EXPECT_EQ(o.ResolveMatcher(300, 10), MatcherType::kSequential);
  o.matcher = MatcherType::kSequential;
  EXPECT_EQ(o.ResolveMatcher(10, 10), MatcherType::kSequential);
  EXPECT_EQ(MatcherTypeFromName("spatial"), MatcherType::kSpatial);
  EXPECT_THROW(MatcherTypeFromName("vocab"), std::invalid_argument);
}

// 300 photos (issue 4: "scale sensibly to 300 photos, no exhaustive
// matching there"): the arguments RunReconstruction gives COLMAP, recorded by
// a stand-in that fails at the mapper. With GPS on a 15 x 20 grid: spatial
// matching on the GPS positions; without GPS: sequential with quadratic overlap.
std::vector<std::string> MatcherArgvFor300Photos(bool with_gps, const std::string& tag) {
  const fs::path root = testing::FreshTmp("scaling_" + tag);
  fs::create_directories(root / "in");
  for (int i = 0; i < 300; ++i) {
    char name[32];
    std::snprintf(name, sizeof(name), "IMG_%03d.jpg", i);
    const fs::path path = root / "in" / name;
    WriteBytes(path, FakeJpeg(64, 48));
    if (with_gps) {
      ExifWriteData d;
      d.width = 64, d.height = 48;
      d.gps =
          ExifGps{46.84 + (i % 20) * 20.0 / 111200.0, -91.99 + (i / 20) * 20.0 / 76000.0, 240.0};
      WriteExif(path.string(), d);
    }
  }
  const fs::path fake = root / "fake colmap";
  const fs::path args = root / "args.txt";
  std::ofstream(fake)
      << "#!/bin/sh\necho \"$@\" >> '" << args.string()
      << "'\nif [ \"$1\" = mapper ]; then echo \"mapper stops here\" >&2; exit 3; fi\n"
      << "exit 0\n";
  fs::permissions(fake, fs::perms::owner_all);
  ReconstructOptions o;
  o.colmap_executable = fake.string();
  try {
    RunReconstruction(o, root / "in", root / "ws");
    ADD_FAILURE() << "the stand-in's mapper fails";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kNoAnswer);
    ExpectMentions(e, "mapper stops here");
  }
  std::vector<std::string> lines;
  std::ifstream in(args);
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

TEST(ReconstructScaling, ThreeHundredPhotosWithGpsUseSpatialMatching) {
  const auto lines = MatcherArgvFor300Photos(true, "gps");
  ASSERT_EQ(lines.size(), 3u);  // extract, match, map
  EXPECT_EQ(lines[0].rfind("feature_extractor", 0), 0u) << lines[0];
  const std::string& match = lines[1];
  EXPECT_EQ(match.rfind("spatial_matcher", 0), 0u) << match;
  EXPECT_NE(match.find("--SpatialMatching.is_gps 1"), std::string::npos) << match;
  EXPECT_NE(match.find("--SpatialMatching.ignore_z 1"), std::string::npos) << match;
  EXPECT_NE(match.find("--SpatialMatching.max_num_neighbors 20"), std::string::npos) << match;
  EXPECT_NE(match.find("--SiftMatching.use_gpu 0"), std::string::npos) << match;
  EXPECT_EQ(lines[2].rfind("mapper", 0), 0u) << lines[2];
}

TEST(ReconstructScaling, ThreeHundredPhotosWithoutGpsUseSequentialMatching) {
  const auto lines = MatcherArgvFor300Photos(false, "nogps");
  ASSERT_EQ(lines.size(), 3u);
  const std::string& match = lines[1];
  EXPECT_EQ(match.rfind("sequential_matcher", 0), 0u) << match;
  EXPECT_NE(match.find("--SequentialMatching.overlap 10"), std::string::npos) << match;
  EXPECT_NE(match.find("--SequentialMatching.quadratic_overlap 1"), std::string::npos) << match;
}

// ------------------------------------------------------------- brighton

TEST(ReconstructBrighton, RegistersAtLeast16AndSkipsTheBadFiles) {
  GEOALIGN_REQUIRE_BRIGHTON();
  const Json& r = Brighton().report;
  EXPECT_EQ(r["num_images_used"].get<int>(), 18);
  EXPECT_GE(r["num_registered"].get<int>(), 16) << r["unregistered"].dump();
  ASSERT_EQ(r["skipped"].size(), 2u);
  EXPECT_EQ(r["skipped"][0]["name"], "flight notes.txt");
  EXPECT_EQ(r["skipped"][1]["name"], "truncated copy.jpg");
  EXPECT_NE(r["skipped"][1]["reason"].get<std::string>().find("truncated"), std::string::npos);
  EXPECT_EQ(r["matcher"], "exhaustive");
  EXPECT_EQ(r["exif_summary"]["with_gps"].get<int>(), 18);
  EXPECT_GT(r["num_points"].get<int>(), 1000);
  // Speed (issue 4: under 4 minutes on 2 cores). The machine running the
  // tests may be shared, so the check uses COLMAP's CPU time over 2 cores
  // (plus our own steps) rather than the wall clock.
  const Json& t = r["timings"];
  const double two_core_estimate_s = t["colmap_cpu_s"].get<double>() / 2.0 +
                                     (t["total_s"].get<double>() - t["colmap_s"].get<double>());
  EXPECT_LT(two_core_estimate_s, 240.0) << t.dump();
  std::cout << "brighton: 2-core estimate " << two_core_estimate_s << " s, wall "
            << Brighton().time_s << " s\n";
  std::cout << "brighton: registered " << r["num_registered"] << "/18, points " << r["num_points"]
            << ", timings " << r["timings"].dump() << "\n";
}

TEST(ReconstructBrighton, LevelledCamerasFlyLevel) {
  GEOALIGN_REQUIRE_BRIGHTON();
  const LeveledWorkspace ws = LoadLeveledWorkspace(Brighton().workspace);
  ASSERT_GE(ws.images.size(), 16u);
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e300), hi = -lo;
  for (const auto& im : ws.images) {
    const Eigen::Vector3d c = im.cam_from_world.Inverse().translation;
    lo = lo.cwiseMin(c);
    hi = hi.cwiseMax(c);
    // Near-nadir: the optical axis points down (-Z) in the levelled frame.
    const Eigen::Vector3d axis = im.cam_from_world.rotation.conjugate() * Eigen::Vector3d::UnitZ();
    EXPECT_LT(axis.z(), -0.95) << im.name;
  }
  const double horizontal = (hi - lo).head<2>().norm();
  const double height_range = hi.z() - lo.z();
  EXPECT_GT(lo.z(), 0.0) << "cameras above the ground";
  std::cout << "brighton levelled: camera height range " << height_range << " = "
            << 100.0 * height_range / horizontal << "% of the horizontal extent " << horizontal
            << "\n";
  // Levelled on gravity: the photos carry DJI barometric altitudes, whose
  // GPS vertical is precise; the ground under the flight slopes towards the
  // lake by about 3.5 degrees (the ground plane's normal is that far from the
  // GPS vertical, from the gimbal's gravity too), so the ground-normal
  // levelling tilted the flight by 4.2% of its extent.
  const Json level = ReadJsonFile(Brighton().workspace / "level.json");
  const Json& leveling = level["leveling"];
  // All three cues are there (a DJI flight held at one barometric altitude)
  // and agree; combined, up is known to a few tenths of a degree.
  EXPECT_EQ(leveling["up_source"], "flight_plane+gps_vertical+gimbal") << leveling.dump();
  EXPECT_LT(leveling["gravity"]["gps_vertical"]["sigma_deg"].get<double>(), 0.3);
  EXPECT_EQ(leveling["gravity"]["gimbal"]["status"], "ok") << leveling.dump();
  EXPECT_EQ(leveling["gravity"]["flight_plane"]["status"], "ok") << leveling.dump();
  EXPECT_FALSE(leveling["gravity"]["disagree"].get<bool>()) << leveling.dump();
  EXPECT_LT(leveling["gravity"]["disagreement_deg"].get<double>(), 2.0);
  EXPECT_LT(leveling["tilt_sigma_deg"].get<double>(), 0.3);
  EXPECT_GT(leveling["ground_slope_deg"].get<double>(), 2.0);
  EXPECT_LT(leveling["ground_slope_deg"].get<double>(), 5.0);
  std::cout << "brighton leveling: up from " << leveling["up_source"] << ", ground slope "
            << leveling["ground_slope_deg"] << " deg, gps sigma "
            << leveling["gravity"]["gps_vertical"]["sigma_deg"] << " deg, gimbal vs gps "
            << leveling["gravity"]["disagreement_deg"] << " deg\n";
  // level.json and the points.
  EXPECT_GT(level["num_inliers"].get<int>(), 0.3 * level["num_points"].get<int>());
  EXPECT_EQ(ws.points.size(), ws.points.colors.size());
  EXPECT_EQ(ws.points.size(), ws.points.track_lengths.size());
  EXPECT_TRUE(fs::exists(ws.images[0].path)) << ws.images[0].path;
  // Ground at Z = 0 (through the ground's centroid; it slopes): the median
  // point height is near 0 relative to the flight height.
  std::vector<double> z;
  for (const auto& p : ws.points.positions) z.push_back(p.z());
  std::nth_element(z.begin(), z.begin() + z.size() / 2, z.end());
  EXPECT_LT(std::abs(z[z.size() / 2]), 0.05 * lo.z());
}

TEST(ReconstructBrighton, GpsPriorGivesMetricScaleAndHeading) {
  GEOALIGN_REQUIRE_BRIGHTON();
  const Json& g = Brighton().report["gps_prior"];
  ASSERT_TRUE(g.is_object());
  ASSERT_EQ(g["status"], "ok") << g.dump();
  EXPECT_GE(g["num_inliers"].get<int>(), 14);
  // The flight is about 40 m above its take-off point (DJI relative
  // altitude); the ground under the flight is not the take-off point, so the
  // levelled camera heights times the scale must agree within 25%.
  const LeveledWorkspace ws = LoadLeveledWorkspace(Brighton().workspace);
  double mean_h = 0;
  for (const auto& im : ws.images) mean_h += im.cam_from_world.Inverse().translation.z();
  mean_h /= ws.images.size();
  const double scale = g["scale_m_per_unit"].get<double>();
  EXPECT_NEAR(mean_h * scale, 40.0, 10.0) << "scale " << scale;
  EXPECT_LT(g["residuals_m"]["rms"].get<double>(), 3.0);
  // Levelled on the GPS vertical, an unconstrained fit finds no tilt left.
  EXPECT_LT(g["tilt_deg"].get<double>(), 1.0);
  std::cout << "brighton gps prior: scale " << scale << " m/unit, flight height " << mean_h * scale
            << " m, heading " << g["heading_deg"] << ", rms " << g["residuals_m"]["rms"] << " m\n";
}

// The focal/height trade-off on a real near-nadir flight: COLMAP's bundle
// adjustment alone put the focal at 2808 px (the lens: 3.61 mm on a 6.17 mm
// wide sensor, 2340 px at 4000 px) and the cameras 47 m above the ground for
// a flight DJI logged 40 m above its take-off. The focal is weighed towards
// the EXIF's and the model rebuilt with it.
TEST(ReconstructBrighton, FocalIsWeighedTowardsTheLens) {
  GEOALIGN_REQUIRE_BRIGHTON();
  const Json& f = Brighton().report["focal"];
  ASSERT_TRUE(f.is_object());
  EXPECT_EQ(f["status"], "adjusted") << f.dump();
  EXPECT_EQ(f["prior"]["source"], "exif_35mm");
  const double lens_px = 3.61 / 6.17 * 4000.0;
  EXPECT_LT(std::abs(f["final_px"].get<double>() - lens_px) / lens_px, 0.03) << f.dump();
  const ColmapModel model = ReadColmapModel(fs::path(Brighton().workspace) / "model");
  ASSERT_EQ(model.cameras.size(), 1u);
  EXPECT_NEAR(model.cameras[0].params[0], f["final_px"].get<double>(), 1e-6);
  std::cout << "brighton focal: " << f.dump() << "\n";
}

TEST(ReconstructBrighton, WorkspaceFilesAreComplete) {
  GEOALIGN_REQUIRE_BRIGHTON();
  const fs::path ws = Brighton().workspace;
  for (const char* f :
       {"logs/extract.log", "logs/match.log", "logs/map.log", "colmap/database.db",
        "model/cameras.bin", "model_leveled/images.bin", "level.json", "reconstruct.json"}) {
    EXPECT_TRUE(fs::exists(ws / f)) << f;
  }
  const ColmapModel model = ReadColmapModel(ws / "model");
  const ColmapModel leveled = ReadColmapModel(ws / "model_leveled");
  const Json level = ReadJsonFile(ws / "level.json");
  const Sim3 l = Sim3::FromMatrix(
      MatrixFromJson(level["leveled_from_model"], 4, 4, "leveled_from_model").topRows<3>());
  ASSERT_EQ(model.points.size(), leveled.points.size());
  for (size_t i = 0; i < model.points.size(); i += 97) {
    EXPECT_LT((l * model.points[i].xyz - leveled.points[i].xyz).norm(), 1e-9);
  }
  const Json& r = Brighton().report;
  EXPECT_TRUE(r["options"].is_object());
  EXPECT_EQ(r["options"]["max_num_features"], ReconstructOptions().max_num_features);
  EXPECT_EQ(r["images"].size(), 18u);
  EXPECT_TRUE(r["images"][0]["gps"].is_object());
}

}  // namespace
}  // namespace geoalign

namespace geoalign {
namespace {

// Issue 4's criterion: the drone flew level (DJI relative altitudes 39.8 to
// 40.2 m), so in the levelled frame the camera heights vary by under 3% of
// the flight's horizontal extent. Levelled on the ground normal it was 4.19%.
TEST(ReconstructBrighton, CameraHeightsVaryUnder3PercentOfExtent) {
  GEOALIGN_REQUIRE_BRIGHTON();
  const LeveledWorkspace ws = LoadLeveledWorkspace(Brighton().workspace);
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e300), hi = -lo;
  for (const auto& im : ws.images) {
    const Eigen::Vector3d c = im.cam_from_world.Inverse().translation;
    lo = lo.cwiseMin(c);
    hi = hi.cwiseMax(c);
  }
  EXPECT_LT(hi.z() - lo.z(), 0.03 * (hi - lo).head<2>().norm());
}

}  // namespace
}  // namespace geoalign
