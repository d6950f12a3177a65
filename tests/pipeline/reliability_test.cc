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
#include <sstream>
#include <string>

#include <gtest/gtest.h>

#include "core/json_io.h"
#include "core/workspace_lock.h"
#include "pipeline/pipeline.h"
#include "tests/pipeline/pipeline_fixture.h"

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
  const pid_t child = fork();
  if (child == 0) {
    const WorkspaceLock held(ws, "doomed");
    kill(getpid(), SIGKILL);
    _exit(0);
  }
  int status = 0;
  waitpid(child, &status, 0);
  ASSERT_TRUE(WIFSIGNALED(status));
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

}  // namespace
}  // namespace geoalign
