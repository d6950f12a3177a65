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

namespace geoalign {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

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

struct Stopped {
  int status = -1;
  bool sent = false;
  double after_signal_s = 0;  // from the signal to the process's end
};

// Starts geoalign ARGS, waits for `needle` on its stderr and `delay_s` more,
// sends `signal` and waits for the end.
Stopped RunAndSignalAfter(const std::string& args, const std::string& needle, double delay_s,
                          int signal) {
  const std::string cmd = std::string(GEOALIGN_BINARY) + " " + args;
  Stopped out;
  int fds[2];
  if (pipe(fds) != 0) return out;
  const pid_t pid = fork();
  if (pid == 0) {
    dup2(fds[1], 2);
    close(fds[0]);
    execl("/bin/sh", "sh", "-c", ("exec " + cmd).c_str(), nullptr);
    _exit(127);
  }
  close(fds[1]);
  FILE* err = fdopen(fds[0], "r");
  char line[4096];
  while (fgets(line, sizeof(line), err)) {
    if (std::string(line).find(needle) != std::string::npos) break;
  }
  std::this_thread::sleep_for(std::chrono::duration<double>(delay_s));
  int status = 0;
  if (waitpid(pid, &status, WNOHANG) == 0) {  // still running
    kill(pid, signal);
    out.sent = true;
  }
  const auto t0 = Clock::now();
  while (fgets(line, sizeof(line), err)) {
  }
  fclose(err);
  if (out.sent) waitpid(pid, &status, 0);
  out.after_signal_s = std::chrono::duration<double>(Clock::now() - t0).count();
  out.status = status;
  return out;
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
  const Stopped r = RunAndSignalAfter(args, "\"stage\":\"render\"", 1.0, SIGINT);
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
  const Stopped r = RunAndSignalAfter(args, "\"stage\":\"render\"", 1.0, SIGTERM);
  ASSERT_TRUE(r.sent) << "the render ended before the signal";
  ASSERT_TRUE(WIFEXITED(r.status)) << "killed by the signal instead of stopping";
  EXPECT_EQ(WEXITSTATUS(r.status), 143);
  EXPECT_LT(r.after_signal_s, 2.0) << "the render went on after SIGTERM";
  ExpectOnlyTheInput(d, ply);
}

}  // namespace
}  // namespace geoalign
