// SIGINT/SIGTERM inside a long loop (issue 17): a render that takes several
// seconds stops within about a second of the signal, exits 130/143 and
// leaves nothing half-written beside its output.
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <random>
#include <string>
#include <thread>

#include <gtest/gtest.h>

#include "core/ply_io.h"
#include "core/scene.h"
#include "tests/cli_runner.h"

namespace geoalign {
namespace {

namespace fs = std::filesystem;

fs::path TmpDir(const std::string& name) {
  const fs::path d = fs::path(GEOALIGN_TEST_TMP_DIR) / ("interrupt_" + name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

// Splats scattered over 10 x 10 model units, each a few percent of the view
// across and faint (opacity 0.03), so that no pixel saturates early: a 2400 px
// render composites every one of them (many seconds on two cores).
fs::path FaintSplats(const fs::path& dir, int n) {
  GaussianSplats s;
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  for (int i = 0; i < n; ++i) {
    s.positions.insert(s.positions.end(), {10 * u(rng), 10 * u(rng), u(rng)});
    s.sh.insert(s.sh.end(), {u(rng) - 0.5f, u(rng) - 0.5f, u(rng) - 0.5f});
    s.opacity_logit.push_back(-3.5f);
    const float log_scale = std::log(0.15f + 0.1f * u(rng));
    s.log_scales.insert(s.log_scales.end(), {log_scale, log_scale, log_scale});
    s.rotations.insert(s.rotations.end(), {1, 0, 0, 0});
  }
  const fs::path p = dir / "faint.ply";
  WriteSplatsPly(p.string(), s);
  return p;
}

void ExpectOnlyTheInput(const fs::path& dir, const fs::path& input) {
  for (const auto& e : fs::directory_iterator(dir)) {
    EXPECT_EQ(e.path(), input) << "left behind: " << e.path();
  }
}

TEST(InterruptCli, SigintDuringALongRenderStopsWithin2SecondsWith130) {
  const fs::path d = TmpDir("render");
  const fs::path ply = FaintSplats(d, 60000);
  const std::string args = "render --json-progress --splats " + ply.string() +
                           " --width 2400 --height 2400 --out " + (d / "o.png").string();
  const SignalledRun r = RunAndSignal(args, {"\"stage\":\"render\""}, SIGINT, 1.0);
  ASSERT_TRUE(r.sent) << "the render ended before the signal";
  ASSERT_TRUE(WIFEXITED(r.status)) << "killed by the signal instead of stopping";
  EXPECT_EQ(WEXITSTATUS(r.status), 130);
  EXPECT_LT(r.after_signal_s, 2.0) << "the render went on after SIGINT";
  ExpectOnlyTheInput(d, ply);
}

TEST(InterruptCli, SigtermDuringALongRenderStopsWith143) {
  const fs::path d = TmpDir("render_term");
  const fs::path ply = FaintSplats(d, 60000);
  const std::string args = "render --json-progress --splats " + ply.string() +
                           " --width 2400 --height 2400 --out " + (d / "o.png").string();
  const SignalledRun r = RunAndSignal(args, {"\"stage\":\"render\""}, SIGTERM, 1.0);
  ASSERT_TRUE(r.sent) << "the render ended before the signal";
  ASSERT_TRUE(WIFEXITED(r.status)) << "killed by the signal instead of stopping";
  EXPECT_EQ(WEXITSTATUS(r.status), 143);
  EXPECT_LT(r.after_signal_s, 2.0) << "the render went on after SIGTERM";
  ExpectOnlyTheInput(d, ply);
}

}  // namespace
}  // namespace geoalign
