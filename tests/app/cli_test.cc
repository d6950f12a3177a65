// The CLI's outside contract: subcommands, --help, exit codes, error lines.
#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <string>

#include <gtest/gtest.h>

#include "tests/cli_runner.h"

namespace {

using Result = geoalign::CliResult;
using geoalign::RunCli;

TEST(Cli, HelpListsEverySubcommandOfTheContract) {
  const Result r = RunCli("--help");
  EXPECT_EQ(r.code, 0);
  for (const char* sub : {"synth", "reconstruct", "render", "register", "georef", "run", "merge",
                          "batch", "version"}) {
    EXPECT_NE(r.out.find(std::string("  ") + sub + " "), std::string::npos) << sub;
    const Result h = RunCli(std::string(sub) + " --help");
    EXPECT_EQ(h.code, 0) << sub << ": " << h.out;
    if (std::string(sub) != "version") {
      EXPECT_NE(h.out.find("--json-progress"), std::string::npos) << sub;
    }
  }
}

TEST(Cli, UnknownFlagIsUsageError) {
  const Result r = RunCli("register --no-such-flag");
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(r.out.rfind("error: ", 0), 0u) << r.out;
}

TEST(Cli, MissingRequiredFlagIsUsageError) {
  const Result r = RunCli("register --query a.png");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.out.find("--satellite"), std::string::npos) << r.out;
}

TEST(Cli, LevelUpTakesAutoOrGround) {
  for (const char* cmd : {"reconstruct --images /tmp --workspace /tmp/x",
                          "run --images /tmp --satellite s.tif --out /tmp/x"}) {
    const Result r = RunCli(std::string(cmd) + " --level-up sideways");
    EXPECT_EQ(r.code, 2) << cmd;
    EXPECT_NE(r.out.find("--level-up"), std::string::npos) << r.out;
  }
  EXPECT_NE(RunCli("reconstruct --help").out.find("--level-up"), std::string::npos);
}

TEST(Cli, UnknownSubcommandIsUsageError) {
  EXPECT_EQ(RunCli("frobnicate").code, 2);
  EXPECT_EQ(RunCli("").code, 2);
}

TEST(Cli, UnreadableFileIsBadInputNamingTheFile) {
  const Result r = RunCli(
      "register --query /nonexistent/q.png --satellite /nonexistent/s.tif --out /tmp/r.json");
  EXPECT_EQ(r.code, 3);
  EXPECT_NE(r.out.find("error: /nonexistent/q.png"), std::string::npos) << r.out;
}

TEST(Cli, Version) {
  const Result r = RunCli("version");
  EXPECT_EQ(r.code, 0);
  EXPECT_EQ(r.out.rfind("geoalign ", 0), 0u);
}

}  // namespace
