// batch --engine slurm against a real Slurm cluster (scripts/slurm-local.sh
// starts a one-node one; scripts/test.sh does so before ctest). The tasks and
// the summary job are real Slurm jobs running the real geoalign binary; the
// flights' `run` is the stand-in of batch_test.cc (a shell script with known
// outcomes: ok, corrupt input, or one that runs until Slurm kills it and then
// exits 0, so that only Slurm's verdict can make it failed), except in the
// CLI test, which runs the real `geoalign run` on a photo it cannot read.
// The suite submits the over-time batch first (Slurm's shortest limit is one
// minute) and checks it last, so that the other tests run meanwhile.
#include "pipeline/batch_slurm.h"

#include <sys/stat.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <thread>

#include <gtest/gtest.h>

#include "core/subprocess.h"
#include "tests/cli_runner.h"

namespace geoalign {
namespace {

namespace fs = std::filesystem;

bool SlurmReachable() {
  SubprocessOptions so;
  so.argv = {"sinfo", "-h"};
  so.on_line = [](const std::string&) {};
  return RunSubprocess(so).Succeeded();
}

bool RunQuiet(const std::vector<std::string>& argv) {
  SubprocessOptions so;
  so.argv = argv;
  so.on_line = [](const std::string&) {};
  return RunSubprocess(so).Succeeded();
}

// Polls until `done` or `timeout_s`; returns whether it became true.
template <typename F>
bool WaitFor(F done, double timeout_s) {
  const auto end = std::chrono::steady_clock::now() +
                   std::chrono::milliseconds(static_cast<int>(timeout_s * 1000));
  while (std::chrono::steady_clock::now() < end) {
    if (done()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
  }
  return done();
}

bool JobEnded(const std::string& id) {
  const std::string s = SlurmJobState(id);
  return s != "PENDING" && s != "RUNNING" && s != "COMPLETING" && s != "CONFIGURING";
}

class BatchSlurm : public ::testing::Test {
 protected:
  static fs::path Root() { return fs::path(GEOALIGN_TEST_TMP_DIR) / "batch_slurm"; }

  static void MakeFlight(const fs::path& survey, const std::string& name, const char* marker) {
    fs::create_directories(survey / name);
    std::ofstream(survey / name / "IMG_0001.JPG") << "x";
    if (marker) std::ofstream(survey / name / marker) << "";
  }

  static BatchOptions Options() {
    BatchOptions o;
    o.satellite = (Root() / "sat.tif").string();
    o.executable = (Root() / "fake-geoalign").string();
    return o;
  }
  static SlurmOptions Slurm() {
    SlurmOptions s;
    s.mem = "200M";
    s.poll_interval_s = 0.5;
    s.task_program = GEOALIGN_BINARY;
    return s;
  }

  static void SetUpTestSuite() {
    reachable_ = SlurmReachable();
    if (!reachable_) return;
    fs::remove_all(Root());
    fs::create_directories(Root());
    std::ofstream(Root() / "sat.tif") << "x";
    // Stand-in for `geoalign run --images I --satellite S --out W ...`.
    std::ofstream(Root() / "fake-geoalign") << R"(#!/bin/sh
images="$3"; out="$7"
mkdir -p "$out/outputs"
if [ -e "$images/corrupt" ]; then echo "error: $images/IMG_0001.JPG: corrupt JPEG" >&2; exit 3; fi
if [ -e "$images/endless" ]; then
  trap 'exit 0' TERM
  touch "$out/started"
  sleep 600 & wait
  exit 0
fi
echo x >> "$out/runs"
echo '{"status":"ok","summary":{"photos_georeferenced":12}}' > "$out/outputs/report.json"
exit 0
)";
    ::chmod((Root() / "fake-geoalign").c_str(), 0755);
    MakeFlight(Root() / "survey", "a_good", nullptr);
    MakeFlight(Root() / "survey", "b_corrupt", "corrupt");
    MakeFlight(Root() / "survey", "c_good", nullptr);
    MakeFlight(Root() / "endless", "long_flight", "endless");
    // The over-time batch goes first: its one-minute limit runs while the
    // other tests do.
    SlurmOptions s = Slurm();
    s.time = "1";
    overtime_ = SubmitSlurmBatch(Options(), s, Root() / "endless", Root() / "overtime");
  }

  void SetUp() override {
    if (!reachable_) {
      GTEST_SKIP() << "no Slurm cluster reachable (sinfo failed); start one with "
                      "`sudo scripts/slurm-local.sh start`";
    }
  }

  static bool reachable_;
  static SlurmSubmission overtime_;
};
bool BatchSlurm::reachable_ = false;
SlurmSubmission BatchSlurm::overtime_;

int CountLines(const fs::path& p) {
  std::ifstream in(p);
  int n = 0;
  for (std::string line; std::getline(in, line);) ++n;
  return n;
}

TEST_F(BatchSlurm, ThreeFlightsOneCorruptThenARerunSkipsTheDoneOnes) {
  const fs::path out = Root() / "out";
  const BatchReport r = RunSlurmBatch(Options(), Slurm(), Root() / "survey", out, nullptr);
  ASSERT_EQ(r.flights.size(), 3u);
  EXPECT_EQ(r.engine, "slurm");
  EXPECT_EQ(r.flights[0].status, "ok");
  EXPECT_EQ(r.flights[0].figures["photos_georeferenced"], 12);
  EXPECT_EQ(r.flights[1].status, "failed");
  EXPECT_EQ(r.flights[1].exit_code, 3);
  EXPECT_NE(r.flights[1].reason.find("corrupt JPEG"), std::string::npos) << r.flights[1].reason;
  EXPECT_EQ(r.flights[2].status, "ok");
  EXPECT_EQ(r.exit_code, ExitCode::kBadInput);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(r.flights[i].job_id, r.array_job_id + "_" + std::to_string(i));
  }
  EXPECT_TRUE(fs::exists(out / "a_good" / "run.log"));  // each task's log beside its workspace

  // The summary job wrote the same summary (Slurm ran `batch --summarize-only`).
  EXPECT_TRUE(fs::exists(out / ".batch" / ("slurm-" + r.summary_job_id + ".out")));
  const Json s = ReadJsonFile(out / "summary.json");
  EXPECT_EQ(s["engine"], "slurm");
  EXPECT_EQ(s["summary_job_id"], r.summary_job_id);
  EXPECT_EQ(s["flights"][1]["job_id"], r.array_job_id + "_1");
  EXPECT_EQ(s["exit_code"], 3);
  EXPECT_TRUE(fs::exists(out / "summary.html"));

  // The local engine on the same folder: the same statuses, codes, reasons.
  const BatchReport local = RunBatch(Options(), Root() / "survey", Root() / "out-local", nullptr);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(local.flights[i].status, r.flights[i].status) << i;
    EXPECT_EQ(local.flights[i].exit_code, r.flights[i].exit_code) << i;
    EXPECT_EQ(local.flights[i].reason, r.flights[i].reason) << i;
  }

  // A rerun submits only the failed flight; the ok ones keep their job ids.
  const BatchReport again = RunSlurmBatch(Options(), Slurm(), Root() / "survey", out, nullptr);
  ASSERT_EQ(again.flights.size(), 3u);
  EXPECT_TRUE(again.flights[0].skipped);
  EXPECT_EQ(again.flights[0].job_id, r.array_job_id + "_0");
  EXPECT_EQ(again.flights[0].status, "ok");
  EXPECT_FALSE(again.flights[1].skipped);
  EXPECT_EQ(again.flights[1].job_id, again.array_job_id + "_0");  // the only task
  EXPECT_EQ(again.flights[1].status, "failed");
  EXPECT_TRUE(again.flights[2].skipped);
  EXPECT_EQ(CountLines(out / "a_good" / "runs"), 1);
  EXPECT_EQ(CountLines(out / "c_good" / "runs"), 1);
  EXPECT_EQ(again.exit_code, ExitCode::kBadInput);
}

TEST_F(BatchSlurm, TaskCancelledMidRunIsFailed) {
  const fs::path out = Root() / "cancelled";
  SlurmOptions s = Slurm();
  s.wait = false;
  const BatchReport queued = RunSlurmBatch(Options(), s, Root() / "endless", out, nullptr);
  ASSERT_EQ(queued.flights.size(), 1u);
  EXPECT_TRUE(queued.flights[0].status == "pending" || queued.flights[0].status == "running")
      << queued.flights[0].status;
  ASSERT_TRUE(WaitFor([&] { return fs::exists(out / "long_flight" / "started"); }, 60))
      << "the task never started";
  // A second batch into the same folder while this one is queued is refused.
  try {
    SubmitSlurmBatch(Options(), Slurm(), Root() / "endless", out);
    ADD_FAILURE() << "a second batch was submitted into a busy folder";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kBadInput);
    EXPECT_NE(std::string(e.what()).find("still queued"), std::string::npos) << e.what();
  }
  ASSERT_TRUE(RunQuiet({"scancel", queued.array_job_id + "_0"}));
  ASSERT_TRUE(WaitFor([&] { return JobEnded(queued.summary_job_id); }, 60));
  // The stand-in exits 0 when it is stopped: Slurm's state makes it failed.
  const Json summary = ReadJsonFile(out / "summary.json");
  ASSERT_EQ(summary["flights"].size(), 1u);
  const Json& f = summary["flights"][0];
  EXPECT_EQ(f["status"], "failed");
  EXPECT_EQ(f["exit_code"], 1);
  EXPECT_NE(f["reason"].get<std::string>().find("cancelled"), std::string::npos) << f["reason"];
  EXPECT_EQ(summary["exit_code"], 1);
}

// The CLI with the real `geoalign run`: --no-wait prints the job ids; the
// summary job writes the summary; a flight whose `run` cannot start (its
// satellite, checked before reconstruct, is no raster; its photo unreadable)
// is a failure with exit 3 and the reason naming the file.
TEST_F(BatchSlurm, CliNoWaitPrintsTheJobIds) {
  const fs::path survey = Root() / "cli-survey", out = Root() / "cli-out";
  MakeFlight(survey, "unreadable", nullptr);
  const CliResult r =
      RunCli("batch --engine slurm --no-wait --slurm-mem 200M --survey '" + survey.string() +
             "' --satellite '" + (Root() / "sat.tif").string() + "' --out '" + out.string() + "'");
  ASSERT_EQ(r.code, 0) << r.out;
  ASSERT_NE(r.out.find("Slurm array job "), std::string::npos) << r.out;
  const size_t at = r.out.find("summary job ");
  ASSERT_NE(at, std::string::npos) << r.out;
  const std::string summary_job = std::to_string(std::stoi(r.out.substr(at + 12)));
  ASSERT_TRUE(WaitFor([&] { return JobEnded(summary_job); }, 60));
  const Json s = ReadJsonFile(out / "summary.json");
  EXPECT_EQ(s["engine"], "slurm");
  EXPECT_EQ(s["summary_job_id"], summary_job);
  EXPECT_EQ(s["flights"][0]["status"], "failed");
  EXPECT_EQ(s["flights"][0]["exit_code"], 3);
  const std::string reason = s["flights"][0]["reason"].get<std::string>();
  EXPECT_TRUE(reason.find("sat.tif: not a readable raster") != std::string::npos ||
              reason.find("no usable photos") != std::string::npos)
      << reason;
}

TEST_F(BatchSlurm, SbatchRefusalIsBadInputWithItsMessage) {
  SlurmOptions s = Slurm();
  s.partition = "no_such_partition";
  try {
    SubmitSlurmBatch(Options(), s, Root() / "survey", Root() / "refused");
    FAIL() << "sbatch accepted an unknown partition";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kBadInput);
    EXPECT_NE(std::string(e.what()).find("partition"), std::string::npos) << e.what();
  }
}

TEST_F(BatchSlurm, TaskOverItsTimeLimitIsFailed) {
  ASSERT_FALSE(overtime_.summary_job_id.empty());
  // One minute, plus Slurm's 30 s time-limit sweep and KillWait.
  ASSERT_TRUE(WaitFor([] { return JobEnded(overtime_.summary_job_id); }, 180));
  const BatchReport r = SummarizeSlurmBatch(Root() / "overtime", "");
  ASSERT_EQ(r.flights.size(), 1u);
  EXPECT_EQ(r.flights[0].status, "failed");
  EXPECT_NE(r.flights[0].reason.find("time limit"), std::string::npos) << r.flights[0].reason;
  const Json s = ReadJsonFile(Root() / "overtime" / "summary.json");
  EXPECT_EQ(s["flights"][0]["status"], "failed");
  EXPECT_EQ(s["exit_code"], 1);
}

// Last: putting the node down kills whatever runs on it (the over-time
// task above has ended by now). A two-flight array on the one node: the good
// flight finishes, then the node goes down under the endless one. That task
// is failed with the reason (the array is --no-requeue: Slurm does not run
// it again), the good one keeps its result, and the summary job, pending on
// the array, runs once the node is back.
TEST_F(BatchSlurm, TaskWhoseNodeGoesDownIsFailedAndTheOthersKeepTheirResults) {
  // Never a real cluster's node: only scripts/slurm-local.sh's own cluster.
  SubprocessOptions config;
  config.argv = {"scontrol", "show", "config"};
  bool local = false;
  config.on_line = [&](const std::string& line) {
    local |=
        line.rfind("ClusterName", 0) == 0 && line.find("= geoalign-local") != std::string::npos;
  };
  RunSubprocess(config);
  if (!local) GTEST_SKIP() << "not the one-node cluster of scripts/slurm-local.sh";
  const fs::path survey = Root() / "nodefail-survey", out = Root() / "nodefail";
  MakeFlight(survey, "a_good", nullptr);
  MakeFlight(survey, "b_long", "endless");
  SlurmOptions s = Slurm();
  s.wait = false;
  const SlurmSubmission sub = SubmitSlurmBatch(Options(), s, survey, out);
  ASSERT_EQ(sub.flights_submitted, 2);
  const std::string good = sub.array_job_id + "_0", doomed = sub.array_job_id + "_1";
  struct Cancel {  // the endless task never outlives the test
    std::string id;
    ~Cancel() { RunQuiet({"scancel", id}); }
  } cancel{doomed};
  ASSERT_TRUE(WaitFor([&] { return fs::exists(out / "b_long" / "started") && JobEnded(good); }, 90))
      << "the tasks did not run";
  ASSERT_EQ(SlurmJobState(good), "COMPLETED");
  // Only this test's task may be running on the node it takes down.
  SubprocessOptions so;
  so.argv = {"squeue", "-h", "-t", "RUNNING", "-o", "%i %N"};
  std::vector<std::string> running;
  so.on_line = [&](const std::string& line) { running.push_back(line); };
  ASSERT_TRUE(RunSubprocess(so).Succeeded());
  if (running.size() != 1) GTEST_SKIP() << "other jobs run on the cluster; not taking a node down";
  const std::string node = running[0].substr(running[0].find(' ') + 1);
  ASSERT_EQ(running[0].substr(0, running[0].find(' ')), doomed);
  struct Resume {  // the node comes back whatever the test's outcome
    std::string node;
    ~Resume() { RunQuiet({"scontrol", "update", "nodename=" + node, "state=resume"}); }
  } resume{node};
  if (!RunQuiet({"scontrol", "update", "nodename=" + node, "state=down",
                 "reason=geoalign node-failure test"})) {
    GTEST_SKIP() << "scontrol may not set node " << node << " down (not the Slurm admin)";
  }
  ASSERT_TRUE(WaitFor([&] { return SlurmJobState(doomed) == "NODE_FAIL"; }, 60))
      << "state " << SlurmJobState(doomed);
  RunQuiet({"scontrol", "update", "nodename=" + node, "state=resume"});  // may be back already
  const auto node_state = [&] {
    SubprocessOptions q;
    q.argv = {"sinfo", "-h", "-N", "-n", node, "-o", "%T"};
    std::string state;
    q.on_line = [&](const std::string& line) { state = line; };
    RunSubprocess(q);
    return state;
  };
  const auto up = [&] {  // taking jobs again (others may be queued: mixed, allocated)
    const std::string st = node_state();
    for (const char* ok : {"idle", "mixed", "allocated", "completing"}) {
      if (st.rfind(ok, 0) == 0) return true;
    }
    return false;
  };
  ASSERT_TRUE(WaitFor(up, 60)) << "node " << node << " did not come back: " << node_state();
  ASSERT_TRUE(WaitFor([&] { return JobEnded(sub.summary_job_id); }, 120))
      << "the summary job did not run after the node came back";
  // It ran (its exit code is the batch's: 1, so Slurm says FAILED) and wrote the summary.
  EXPECT_TRUE(fs::exists(out / ".batch" / ("slurm-" + sub.summary_job_id + ".out")));
  EXPECT_EQ(SlurmJobState(doomed), "NODE_FAIL") << "the task was queued again";
  const Json summary = ReadJsonFile(out / "summary.json");
  ASSERT_EQ(summary["flights"].size(), 2u);
  EXPECT_EQ(summary["flights"][0]["status"], "ok");
  EXPECT_EQ(summary["flights"][0]["figures"]["photos_georeferenced"], 12);
  const Json& f = summary["flights"][1];
  EXPECT_EQ(f["status"], "failed");
  EXPECT_EQ(f["exit_code"], 1);
  EXPECT_EQ(f["job_id"], doomed);
  const std::string reason = f["reason"].get<std::string>();
  EXPECT_NE(reason.find("killed: its node failed (node " + node), std::string::npos) << reason;
  EXPECT_EQ(summary["exit_code"], 1);
}

}  // namespace
}  // namespace geoalign
