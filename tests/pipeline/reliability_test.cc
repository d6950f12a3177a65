// Hostile but realistic use of a finished workspace (the Pipeline fixture's):
// bad options refused before any stage touches it, one writer at a time,
// SIGINT/SIGTERM stopping at the next stage with 130/143 and a resumable
// workspace (issue 17).
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <map>
#include <random>
#include <sstream>
#include <string>

#include <gtest/gtest.h>

#include "core/json_io.h"
#include "core/nadir_view.h"
#include "core/ply_io.h"
#include "core/workspace_lock.h"
#include "pipeline/pipeline.h"
#include "tests/pipeline/pipeline_fixture.h"
#include "tests/stale_lock.h"

namespace geoalign {
namespace {

namespace fs = std::filesystem;

std::string Slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// The georeference a finished run leaves: what a bad rerun must not destroy.
std::map<std::string, std::string> Georeference(const fs::path& ws) {
  std::map<std::string, std::string> files;
  for (const char* f :
       {"georef.json", "outputs/cameras.csv", "outputs/ortho.tif", "outputs/model_geo.ply"}) {
    files[f] = fs::exists(ws / f) ? Slurp(ws / f) : std::string("(missing)");
  }
  return files;
}

fs::path CopyOfWs(const std::string& name) {
  const fs::path ws = fs::path(GEOALIGN_TEST_TMP_DIR) / "pipeline" / name;
  fs::remove_all(ws);
  fs::copy(fs::path(GEOALIGN_TEST_TMP_DIR) / "pipeline" / "ws", ws, fs::copy_options::recursive);
  return ws;
}

TEST_F(Pipeline, BadOptionsAreRefusedBeforeAnyStageTouchesTheWorkspace) {
  ASSERT_EQ(run_.code, 0) << run_.out;
  const fs::path ws = CopyOfWs("ws_bad_options");
  const auto before = Georeference(ws);
  ASSERT_EQ(before.at("georef.json").find("(missing)"), std::string::npos);
  const std::string run = RunArgs(Survey() / "images", ws);
  for (const char* flags :
       {"--epsg 99999", "--ground-height nan", "--ground-height inf", "--prior-radius-m 1e12",
        "--prior-radius-m inf", "--min-confidence nan", "--prior-lat 200 --prior-lon 0"}) {
    const CliResult r = RunCli(run + " " + flags);
    EXPECT_EQ(r.code, 2) << flags << ": " << r.out;
    EXPECT_NE(r.out.find("error: "), std::string::npos) << r.out;
    EXPECT_TRUE(Georeference(ws) == before) << flags << " changed the georeference";
  }
  const CliResult georef = RunCli("georef --workspace " + Q(ws) + " --satellite " +
                                  Q(Survey() / "satellite.tif") + " --epsg 99999");
  EXPECT_EQ(georef.code, 2) << georef.out;
  EXPECT_TRUE(Georeference(ws) == before);

  const fs::path merged = Root() / "merged_bad";
  CliResult m = RunCli("merge --workspaces " + Q(ws) + " --out " + Q(merged) + " --epsg 99999");
  EXPECT_EQ(m.code, 2) << m.out;
  EXPECT_NE(m.out.find("--epsg"), std::string::npos) << m.out;
  m = RunCli("merge --workspaces " + Q(ws) + " " + Q(ws) + " --out " + Q(merged));
  EXPECT_EQ(m.code, 2) << m.out;
  EXPECT_NE(m.out.find("twice"), std::string::npos) << m.out;

  // An --out that cannot be a folder: exit 3 naming it, not an internal error.
  std::ofstream(Root() / "a_file") << "x";
  const CliResult under_file = RunCli(RunArgs(Survey() / "images", Root() / "a_file" / "ws"));
  EXPECT_EQ(under_file.code, 3) << under_file.out;
  EXPECT_NE(under_file.out.find("a_file"), std::string::npos) << under_file.out;
  // The photo folder as the workspace: a usage error, nothing written there.
  const CliResult into_images = RunCli(RunArgs(Survey() / "images", Survey() / "images"));
  EXPECT_EQ(into_images.code, 2) << into_images.out;
  EXPECT_FALSE(fs::exists(Survey() / "images" / "manifest.json"));
}

TEST(PipelineOptionsTable, EveryBadOptionIsInvalidBeforeAnythingRuns) {
  auto invalid = [](const std::function<void(PipelineOptions*)>& change, const char* fragment) {
    PipelineOptions o;
    std::string why;
    ASSERT_TRUE(o.IsValid(&why)) << why;
    change(&o);
    EXPECT_FALSE(o.IsValid(&why)) << fragment;
    EXPECT_NE(why.find(fragment), std::string::npos) << why;
  };
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  invalid([](PipelineOptions* o) { o->epsg = 99999; }, "--epsg");
  invalid([&](PipelineOptions* o) { o->ground_height_m = nan; }, "--ground-height");
  invalid([&](PipelineOptions* o) { o->ground_height_m = inf; }, "--ground-height");
  invalid([](PipelineOptions* o) { o->prior_radius_m = 1e12; }, "--prior-radius-m");
  invalid([&](PipelineOptions* o) { o->prior_radius_m = inf; }, "--prior-radius-m");
  invalid([&](PipelineOptions* o) { o->registration.min_confidence = nan; }, "confidence");
  invalid(
      [](PipelineOptions* o) {
        o->prior_lat = 200;
        o->prior_lon = 0;
      },
      "out of range");
  PipelineOptions utm;
  utm.epsg = 32633;
  std::string why;
  EXPECT_TRUE(utm.IsValid(&why)) << why;
}

TEST_F(Pipeline, ARejectedRerunLeavesNothingOfTheEarlierSuccess) {
  ASSERT_EQ(run_.code, 0) << run_.out;
  const fs::path ws = CopyOfWs("ws_rejected");
  ASSERT_TRUE(fs::exists(ws / "outputs" / "map.jpg"));
  // A gate no registration passes: register reruns and rejects.
  const CliResult r = RunCli(RunArgs(Survey() / "images", ws) + " --min-confidence 0.999");
  ASSERT_EQ(r.code, 4) << r.out;
  EXPECT_FALSE(fs::exists(ws / "georef.json"));
  EXPECT_FALSE(fs::exists(ws / "outputs" / "cameras.csv"));
  EXPECT_FALSE(fs::exists(ws / "outputs" / "map.jpg")) << "the earlier success's map stayed";
  const Json manifest = ReadJsonFile(ws / "manifest.json");
  for (const auto& s : manifest["stages"]) {
    if (s["stage"] == "georef" || s["stage"] == "export") {
      ADD_FAILURE() << "the manifest still records " << s.dump();
    }
  }
  EXPECT_EQ(ReadJsonFile(ws / "outputs" / "report.json")["status"], "rejected");
}

TEST_F(Pipeline, OneWriterPerWorkspace) {
  ASSERT_EQ(run_.code, 0) << run_.out;
  const fs::path ws = CopyOfWs("ws_locked");
  const auto before = Georeference(ws);
  {
    // This test process holds the workspace: a `run` (another process) refuses.
    const WorkspaceLock held(ws, "test");
    const CliResult second = RunCli(RunArgs(Survey() / "images", ws) + " --force");
    EXPECT_EQ(second.code, 3) << second.out;
    EXPECT_NE(second.out.find("in use"), std::string::npos) << second.out;
    EXPECT_NE(second.out.find("pid " + std::to_string(getpid())), std::string::npos) << second.out;
    EXPECT_TRUE(Georeference(ws) == before) << "the refused run changed the workspace";
  }
  // A lock left by a process that died (a SIGKILLed run): taken over, and said so.
  const pid_t child = geoalign::testing::LeaveStaleLock(ws, "doomed");
  ASSERT_GT(child, 0) << "the lock holder did not die by SIGKILL";
  ASSERT_TRUE(fs::exists(WorkspaceLock::LockPath(ws)));
  const CliResult after = RunCli(RunArgs(Survey() / "images", ws));
  EXPECT_EQ(after.code, 0) << after.out;
  EXPECT_NE(after.out.find("took over a stale workspace lock (pid " + std::to_string(child)),
            std::string::npos)
      << after.out;
  EXPECT_FALSE(fs::exists(WorkspaceLock::LockPath(ws))) << "the lock outlived its run";
  const Json report = ReadJsonFile(ws / "outputs" / "report.json");
  EXPECT_NE(report.dump().find("took over a stale workspace lock"), std::string::npos);
}

// The render stops inside its loops (or, when it was quicker, the run stops
// before the next stage): either way nothing of it is half-written.
void ExpectNoHalfWrittenRender(const fs::path& ws) {
  EXPECT_EQ(fs::exists(ws / "nadir.png"), fs::exists(ws / "nadir.json"));
  for (const auto& e : fs::directory_iterator(ws)) {
    EXPECT_EQ(e.path().filename().string().find(".tmp"), std::string::npos) << e.path();
  }
}

TEST_F(Pipeline, SigintStopsRunAtTheNextStageAndTheRerunResumes) {
  ASSERT_EQ(run_.code, 0) << run_.out;
  const fs::path ws = CopyOfWs("ws_sigint");
  // A changed render size reruns every stage after reconstruct: SIGINT as the
  // render (seconds) starts stops the run before registration.
  bool sent = false;
  const int status =
      RunAndSignal(RunArgs(Survey() / "images", ws) + " --render-size 1500 --json-progress",
                   {"\"stage\":\"render"}, SIGINT, &sent);
  ASSERT_TRUE(sent) << "never saw the render stage start";
  ASSERT_TRUE(WIFEXITED(status)) << "killed by the signal instead of stopping";
  EXPECT_EQ(WEXITSTATUS(status), 130);
  ExpectNoHalfWrittenRender(ws);
  EXPECT_FALSE(fs::exists(ws / "register.json"));
  EXPECT_FALSE(fs::exists(ws / "georef.json"));
  EXPECT_FALSE(fs::exists(ws / "outputs" / "cameras.csv"));
  EXPECT_FALSE(fs::exists(WorkspaceLock::LockPath(ws)));
  const Json stopped = ReadJsonFile(ws / "outputs" / "report.json");
  EXPECT_EQ(stopped["status"], "interrupted") << stopped.dump();
  EXPECT_NE(stopped["reason"].get<std::string>().find("SIGINT"), std::string::npos);

  const CliResult resumed = RunCli(RunArgs(Survey() / "images", ws) + " --render-size 1500");
  ASSERT_EQ(resumed.code, 0) << resumed.out;
  const Json report = ReadJsonFile(ws / "outputs" / "report.json");
  EXPECT_EQ(report["stages"][0]["status"], "skipped (up to date)");
  EXPECT_EQ(report["stages"][2]["status"], "done");
  EXPECT_TRUE(fs::exists(ws / "outputs" / "cameras.csv"));
}

TEST_F(Pipeline, SigtermStopsGeorefWith143) {
  ASSERT_EQ(run_.code, 0) << run_.out;
  const fs::path ws = CopyOfWs("ws_sigterm");
  bool sent = false;
  const int status =
      RunAndSignal("georef --workspace " + Q(ws) + " --satellite " + Q(Survey() / "satellite.tif") +
                       " --render-size 1500 --json-progress",
                   {"\"stage\":\"render"}, SIGTERM, &sent);
  ASSERT_TRUE(sent) << "never saw the render stage start";
  ASSERT_TRUE(WIFEXITED(status)) << "killed by the signal instead of stopping";
  EXPECT_EQ(WEXITSTATUS(status), 143);
  ExpectNoHalfWrittenRender(ws);
  EXPECT_FALSE(fs::exists(ws / "register.json"));
  EXPECT_FALSE(fs::exists(ws / "georef.json"));
  EXPECT_EQ(ReadJsonFile(ws / "outputs" / "report.json")["status"], "interrupted");
}

fs::path ElsewhereRaster() {
  return fs::path(GEOALIGN_SHARED_DATA_DIR) / "naip_minnesota" / "naip_20200831.tif";
}

// A satellite raster of another place (Minnesota, for a flight in Colorado):
// bad input naming it and saying how far the photos are, before any stage
// (no COLMAP minute) and without touching a finished workspace.
TEST_F(Pipeline, ASatelliteOfElsewhereIsBadInputBeforeAnyStage) {
  ASSERT_EQ(run_.code, 0) << run_.out;
  const fs::path other = ElsewhereRaster();
  if (!fs::exists(other)) GTEST_SKIP() << "needs ../shared/data/naip_minnesota";
  const fs::path fresh = Root() / "ws_elsewhere";
  fs::remove_all(fresh);
  const std::string images = Q(Survey() / "images");
  const CliResult run =
      RunCli("run --images " + images + " --satellite " + Q(other) + " --out " + Q(fresh));
  EXPECT_EQ(run.code, 3) << run.out;
  EXPECT_NE(run.out.find("error: " + other.string() + ": does not cover the photos"),
            std::string::npos)
      << run.out;
  EXPECT_NE(run.out.find(" km from the raster"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("--no-gps-prior"), std::string::npos) << run.out;
  EXPECT_FALSE(fs::exists(fresh / "colmap")) << "reconstruction started";
  EXPECT_FALSE(fs::exists(fresh / "reconstruct.json"));

  const fs::path ws = CopyOfWs("ws_elsewhere_georef");
  const auto before = Georeference(ws);
  const CliResult georef = RunCli("georef --workspace " + Q(ws) + " --satellite " + Q(other));
  EXPECT_EQ(georef.code, 3) << georef.out;
  EXPECT_NE(georef.out.find(other.string() + ": does not cover the photos"), std::string::npos)
      << georef.out;
  EXPECT_TRUE(Georeference(ws) == before) << "the refused georef changed the workspace";
  EXPECT_TRUE(fs::exists(ws / "nadir.png"));

  const fs::path located = Root() / "locate_elsewhere";
  fs::remove_all(located);
  const CliResult locate =
      RunCli("locate --images " + images + " --satellite " + Q(other) + " --out " + Q(located));
  EXPECT_EQ(locate.code, 3) << locate.out;
  EXPECT_NE(locate.out.find(other.string() + ": does not cover the photos"), std::string::npos)
      << locate.out;
  EXPECT_FALSE(fs::exists(located / "locations.csv"));
}

// The user says the GPS is wrong (--no-gps-prior): the raster is not held
// against it, and the run goes on to the reconstruction (stopped there, at
// COLMAP's feature extraction).
TEST_F(Pipeline, WithoutTheGpsPriorTheRasterIsNotCheckedAgainstTheGps) {
  ASSERT_EQ(run_.code, 0) << run_.out;
  const fs::path other = ElsewhereRaster();
  if (!fs::exists(other)) GTEST_SKIP() << "needs ../shared/data/naip_minnesota";
  const fs::path ws = Root() / "ws_elsewhere_nogps";
  fs::remove_all(ws);
  const SignalledRun r =
      RunAndSignal("run --json-progress --no-gps-prior --images " + Q(Survey() / "images") +
                       " --satellite " + Q(other) + " --out " + Q(ws),
                   {"\"stage\":\"extract"}, SIGINT);
  ASSERT_TRUE(r.sent) << "the run never reached the reconstruction";
  ASSERT_TRUE(WIFEXITED(r.status));
  EXPECT_EQ(WEXITSTATUS(r.status), 130);
}

// SIGINT while locate registers the photos: it stops between photos, with
// nothing of its four outputs written.
TEST_F(Pipeline, SigintDuringLocateStopsBetweenPhotosWith130) {
  ASSERT_EQ(synth_.code, 0) << synth_.out;
  const fs::path out = Root() / "locate_sigint";
  fs::remove_all(out);
  const SignalledRun r =
      RunAndSignal("locate --json-progress --images " + Q(Survey() / "images") + " --satellite " +
                       Q(Survey() / "satellite.tif") + " --out " + Q(out),
                   {"\"stage\":\"locate\""}, SIGINT, 0.5);
  ASSERT_TRUE(r.sent) << "locate ended before the signal";
  ASSERT_TRUE(WIFEXITED(r.status)) << "killed by the signal instead of stopping";
  EXPECT_EQ(WEXITSTATUS(r.status), 130);
  EXPECT_LT(r.after_signal_s, 15.0) << "locate went on after SIGINT";
  for (const char* f : {"locations.csv", "locations.geojson", "locate.json", "report.html"}) {
    EXPECT_FALSE(fs::exists(out / f)) << f;
  }
}

// SIGINT while merge reads a large splat model (ASCII, seconds to parse):
// exit 130 and nothing in the output folder.
TEST_F(Pipeline, SigintDuringMergeWritesNothingAndExits130) {
  ASSERT_EQ(run_.code, 0) << run_.out;
  const fs::path a = CopyOfWs("ws_merge_a"), b = CopyOfWs("ws_merge_b");
  GaussianSplats s;
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(-50.0f, 50.0f);
  for (int i = 0; i < 300000; ++i) {
    s.positions.insert(s.positions.end(), {u(rng), u(rng), 0.01f * u(rng)});
    s.sh.insert(s.sh.end(), {0.1f, 0.2f, 0.3f});
    s.opacity_logit.push_back(1.0f);
    s.log_scales.insert(s.log_scales.end(), {-2.0f, -2.0f, -3.0f});
    s.rotations.insert(s.rotations.end(), {1, 0, 0, 0});
  }
  PlyWriteOptions ascii;
  ascii.binary = false;
  WriteSplatsPly((b / "splats.ply").string(), s, {}, ascii);
  const fs::path out = Root() / "merged_sigint";
  fs::remove_all(out);
  const SignalledRun r =
      RunAndSignal("merge --json-progress --workspaces " + Q(a) + " " + Q(b) + " --out " + Q(out),
                   {"merge: residual"}, SIGINT, 0.1);
  ASSERT_TRUE(r.sent) << "merge ended before the signal";
  ASSERT_TRUE(WIFEXITED(r.status)) << "killed by the signal instead of stopping";
  EXPECT_EQ(WEXITSTATUS(r.status), 130);
  std::error_code ec;
  EXPECT_TRUE(!fs::exists(out) || fs::is_empty(out, ec)) << "merge wrote part of its outputs";
}

// The PNG of another render beside nadir.json (what a kill between the
// render's two files, or the register stage's two renames, leaves): the
// render stage is redone, never registered through the wrong view.
TEST_F(Pipeline, ARenderPngOfAnotherRenderIsRenderedAgain) {
  ASSERT_EQ(run_.code, 0) << run_.out;
  const fs::path ws = CopyOfWs("ws_pair");
  const fs::path other = Root() / "pair_other.png";
  const CliResult render =
      RunCli("render --workspace " + Q(ws) + " --width 240 --height 180 --out " + Q(other));
  ASSERT_EQ(render.code, 0) << render.out;
  fs::copy_file(other, ws / "nadir.png", fs::copy_options::overwrite_existing);
  std::string why;
  ASSERT_FALSE(
      NadirImageMatches(ReadJsonFile(ws / "nadir.json"), (ws / "nadir.png").string(), &why));
  // The reconstruction is up to date: only the pair's mismatch reruns the render.
  const CliResult r = RunCli(RunArgs(Survey() / "images", ws));
  ASSERT_EQ(r.code, 0) << r.out;
  const Json report = ReadJsonFile(ws / "outputs" / "report.json");
  bool rendered = false;
  for (const auto& st : report["stages"])
    rendered |= st["stage"] == "render" && st["status"] == "done";
  EXPECT_TRUE(rendered) << report["stages"].dump();
  EXPECT_NE(report["warnings"].dump().find("nadir.png is not the render nadir.json describes"),
            std::string::npos)
      << report["warnings"].dump();
  EXPECT_TRUE(NadirImageMatches(ReadJsonFile(ws / "nadir.json"), (ws / "nadir.png").string(), &why))
      << why;
  EXPECT_NE(ReadNadirViewJson((ws / "nadir.json").string()).width, 240);
}

}  // namespace
}  // namespace geoalign
