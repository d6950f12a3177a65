#pragma once
// The Pipeline suite's fixture: the `test` synth survey and one finished
// `run` on it (Ws()), shared by every test of the suite (one ctest test,
// GEOALIGN_SERIAL_SUITES_pipeline). Tests copy Ws() before changing it.
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "tests/cli_runner.h"

namespace geoalign {

inline std::string Q(const std::filesystem::path& p) { return "'" + p.string() + "'"; }

class Pipeline : public ::testing::Test {
 protected:
  static std::filesystem::path Root() {
    return std::filesystem::path(GEOALIGN_TEST_TMP_DIR) / "pipeline";
  }
  static std::filesystem::path Survey() { return Root() / "survey"; }
  static std::filesystem::path Ws() { return Root() / "ws"; }
  static std::string RunArgs(const std::filesystem::path& images, const std::filesystem::path& ws) {
    return "run --images " + Q(images) + " --satellite " + Q(Survey() / "satellite.tif") +
           " --out " + Q(ws);
  }

  static void SetUpTestSuite() {
    std::filesystem::remove_all(Root());
    std::filesystem::create_directories(Root());
    // --splat-spacing: the world as splats too (tests/pipeline/splats_test.cc).
    synth_ = RunCli("synth --preset test --splat-spacing 1 --out " + Q(Survey()));
    if (synth_.code != 0) return;
    const auto t0 = std::chrono::steady_clock::now();
    run_ = RunCli(RunArgs(Survey() / "images", Ws()));
    run_time_s_ = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }

  void SetUp() override { ASSERT_EQ(synth_.code, 0) << synth_.out; }

  static inline CliResult synth_, run_;
  static inline double run_time_s_ = 0;
};

// The shared runner (tests/cli_runner.h) as the suite's tests call it: the
// wait status, and in *sent whether the signal was sent.
inline int RunAndSignal(const std::string& args, const std::vector<std::string>& needles,
                        int signal, bool* sent) {
  const SignalledRun r = RunAndSignal(args, needles, signal);
  *sent = r.sent;
  return r.status;
}

}  // namespace geoalign
