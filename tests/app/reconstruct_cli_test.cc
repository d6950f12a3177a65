// `geoalign reconstruct`: flags, exit codes and error lines of contract.md,
// COLMAP failures and Ctrl-C (with stand-ins for colmap, so no real run here).
#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <thread>

#include <gtest/gtest.h>

#include "tests/cli_runner.h"

extern char** environ;

namespace {
namespace fs = std::filesystem;

using Result = geoalign::CliResult;
using geoalign::RunCli;

fs::path Tmp(const std::string& name) {
  const fs::path p = fs::path(GEOALIGN_TEST_TMP_DIR) / ("reconstruct_cli_" + name);
  fs::remove_all(p);
  fs::create_directories(p);
  return p;
}

// Three structurally valid JPEGs (markers intact; COLMAP is a stand-in here).
void WriteFakePhotos(const fs::path& dir) {
  fs::create_directories(dir);
  const std::string jpeg(
      "\xFF\xD8\xFF\xC0\x00\x0B\x08\x00\x30\x00\x40\x01\x01\x11\x00"
      "\xFF\xDA\x00\x08\x01\x01\x00\x00\x3F\x00\x12\x34\xFF\xD9",
      29);
  for (const char* n : {"a.jpg", "b.jpg", "c.jpg"})
    std::ofstream(dir / n, std::ios::binary) << jpeg;
}

fs::path WriteScript(const fs::path& path, const std::string& body) {
  std::ofstream(path) << "#!/bin/sh\n" << body;
  fs::permissions(path, fs::perms::owner_all);
  return path;
}

std::string Q(const fs::path& p) { return "'" + p.string() + "'"; }

TEST(ReconstructCli, HelpShowsTheDefaults) {
  const Result r = RunCli("reconstruct --help");
  EXPECT_EQ(r.code, 0);
  for (const char* flag : {"--images", "--workspace", "--max-image-size", "--max-num-features",
                           "--matcher", "--camera-model", "--single-camera", "--json-progress"}) {
    EXPECT_NE(r.out.find(flag), std::string::npos) << flag;
  }
  EXPECT_NE(r.out.find("4000"), std::string::npos) << r.out;
}

TEST(ReconstructCli, UsageErrors) {
  EXPECT_EQ(RunCli("reconstruct --images /tmp").code, 2);
  EXPECT_EQ(RunCli("reconstruct --images /tmp --workspace /tmp/x --matcher vocab").code, 2);
}

TEST(ReconstructCli, BadInputNamesTheFolder) {
  const fs::path dir = Tmp("bad");
  Result r =
      RunCli("reconstruct --images " + Q(dir / "missing dir") + " --workspace " + Q(dir / "ws"));
  EXPECT_EQ(r.code, 3);
  EXPECT_NE(r.out.find("error: " + (dir / "missing dir").string()), std::string::npos) << r.out;
  fs::create_directories(dir / "empty");
  r = RunCli("reconstruct --images " + Q(dir / "empty") + " --workspace " + Q(dir / "ws"));
  EXPECT_EQ(r.code, 3);
  EXPECT_NE(r.out.find("no files"), std::string::npos) << r.out;
  std::ofstream(dir / "empty" / "notes.txt") << "hello";
  r = RunCli("reconstruct --images " + Q(dir / "empty") + " --workspace " + Q(dir / "ws"));
  EXPECT_EQ(r.code, 3);
  EXPECT_NE(r.out.find("notes.txt"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("warning: skipping"), std::string::npos) << r.out;
}

TEST(ReconstructCli, ColmapFailureIsExit4WithItsLastLines) {
  const fs::path dir = Tmp("fail");
  WriteFakePhotos(dir / "photos");
  const fs::path fake =
      WriteScript(dir / "colmap", "echo 'Check failed: out of memory' >&2\nexit 1\n");
  const Result r = RunCli("reconstruct --images " + Q(dir / "photos") + " --workspace " +
                          Q(dir / "ws") + " --colmap " + Q(fake));
  EXPECT_EQ(r.code, 4) << r.out;
  EXPECT_NE(r.out.find("error: COLMAP extract failed"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("out of memory"), std::string::npos) << r.out;
  EXPECT_TRUE(fs::exists(dir / "ws" / "logs" / "extract.log"));
  EXPECT_FALSE(fs::exists(dir / "ws" / "level.json"));
}

// The launcher runs geoalign-full with malloc's tunables (core/huge_pages.h),
// and geoalign-full started without it (as a Slurm task is) execs itself with
// them; COLMAP gets the user's environment without them.
TEST(ReconstructCli, MallocTunablesReachGeoalignNotColmap) {
  if (std::getenv("GLIBC_TUNABLES")) GTEST_SKIP() << "the user's own tunables";
  const fs::path full =
      fs::path(GEOALIGN_BINARY).parent_path() / "libexec" / "geoalign" / "geoalign-full";
  for (const std::string& program : {std::string(GEOALIGN_BINARY), full.string()}) {
    SCOPED_TRACE(program);
    const fs::path dir = Tmp("tunables");
    WriteFakePhotos(dir / "photos");
    const fs::path mine = dir / "colmap.env", parent = dir / "geoalign.env";
    const fs::path fake = WriteScript(
        dir / "colmap", "env > " + Q(mine) + "\ntr '\\0' '\\n' < /proc/$PPID/environ > " +
                            Q(parent) + "\nexit 1\n");
    const Result r =
        geoalign::testing::RunShell(Q(program) + " reconstruct --images " + Q(dir / "photos") +
                                    " --workspace " + Q(dir / "ws") + " --colmap " + Q(fake));
    EXPECT_EQ(r.code, 4) << r.out;
    auto read = [](const fs::path& p) {
      std::ifstream f(p);
      return std::string(std::istreambuf_iterator<char>(f), {});
    };
    const std::string colmap_env = read(mine), geoalign_env = read(parent);
    ASSERT_NE(colmap_env.find("PATH="), std::string::npos) << colmap_env;
    EXPECT_EQ(colmap_env.find("GLIBC_TUNABLES"), std::string::npos) << colmap_env;
    EXPECT_EQ(colmap_env.find("GEOALIGN_MALLOC_TUNABLES"), std::string::npos) << colmap_env;
    EXPECT_NE(geoalign_env.find("GLIBC_TUNABLES=glibc.malloc.hugetlb=1"), std::string::npos)
        << geoalign_env;
  }
}

TEST(ReconstructCli, JsonProgressLines) {
  const fs::path dir = Tmp("progress");
  WriteFakePhotos(dir / "photos");
  const fs::path fake = WriteScript(
      dir / "colmap", "echo 'Processed file [1/3]'\necho 'Processed file [2/3]'\nexit 2\n");
  const Result r = RunCli("reconstruct --json-progress --images " + Q(dir / "photos") +
                          " --workspace " + Q(dir / "ws") + " --colmap " + Q(fake));
  EXPECT_EQ(r.code, 4);
  EXPECT_NE(r.out.find("{\"stage\":\"extract\",\"done\":2,\"total\":3"), std::string::npos)
      << r.out;
}

TEST(ReconstructCli, InterruptStopsColmapAndExits) {
  const fs::path dir = Tmp("interrupt");
  WriteFakePhotos(dir / "photos");
  const fs::path pid_file = dir / "child.pid";
  const fs::path fake =
      WriteScript(dir / "colmap", "echo $$ > " + Q(pid_file) + "\nexec sleep 60\n");
  const std::string bin = GEOALIGN_BINARY;
  const std::string images = (dir / "photos").string(), ws = (dir / "ws").string(),
                    colmap = fake.string();
  std::vector<const char*> argv = {bin.c_str(),    "reconstruct", "--quiet",  "--images",
                                   images.c_str(), "--workspace", ws.c_str(), "--colmap",
                                   colmap.c_str(), nullptr};
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  const std::string err = (dir / "stderr.txt").string();
  posix_spawn_file_actions_addopen(&actions, 2, err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  pid_t pid = 0;
  ASSERT_EQ(
      posix_spawn(&pid, bin.c_str(), &actions, nullptr, const_cast<char**>(argv.data()), environ),
      0);
  posix_spawn_file_actions_destroy(&actions);
  // Wait until the stand-in runs, then Ctrl-C.
  for (int i = 0; i < 200 && !fs::exists(pid_file); ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  ASSERT_TRUE(fs::exists(pid_file));
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  const auto t0 = std::chrono::steady_clock::now();
  ::kill(pid, SIGINT);
  int status = 0;
  ASSERT_EQ(::waitpid(pid, &status, 0), pid);
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_LT(s, 8.0);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 130) << "Ctrl-C is exit 130, not a failed reconstruction (4)";
  std::ifstream in(err);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("interrupted"), std::string::npos) << text;
  // The child is gone (reaped by geoalign, not left running).
  pid_t child = 0;
  std::ifstream(pid_file) >> child;
  ASSERT_GT(child, 0);
  EXPECT_NE(::kill(child, 0), 0) << "colmap stand-in still running";
}

}  // namespace
