#include "core/subprocess.h"

#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

namespace geoalign {
namespace {

TEST(Subprocess, CapturesLinesExitCodeAndLog) {
  const std::string log = std::string(GEOALIGN_TEST_TMP_DIR) + "/sub.log";
  std::filesystem::create_directories(GEOALIGN_TEST_TMP_DIR);
  std::filesystem::remove(log);
  std::vector<std::string> lines;
  SubprocessOptions o;
  o.argv = {"sh", "-c", "echo one; echo two >&2; printf three; exit 7"};
  o.log_path = log;
  o.on_line = [&](const std::string& l) { lines.push_back(l); };
  const SubprocessResult r = RunSubprocess(o);
  EXPECT_TRUE(r.started);
  EXPECT_EQ(r.exit_code, 7);
  EXPECT_FALSE(r.Succeeded());
  ASSERT_EQ(lines.size(), 3u);
  EXPECT_EQ(lines[2], "three");
  EXPECT_EQ(r.TailText(), "one | two | three");
  std::ifstream in(log);
  std::string content((std::istreambuf_iterator<char>(in)), {});
  EXPECT_EQ(content, "one\ntwo\nthree\n");
}

TEST(Subprocess, ArgumentsAreNotShellParsed) {
  std::vector<std::string> lines;
  SubprocessOptions o;
  o.argv = {"printf", "%s\n", "a b; echo injected"};
  o.on_line = [&](const std::string& l) { lines.push_back(l); };
  EXPECT_TRUE(RunSubprocess(o).Succeeded());
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_EQ(lines[0], "a b; echo injected");
}

TEST(Subprocess, MissingProgramIsReportedNotThrown) {
  SubprocessOptions o;
  o.argv = {"/nonexistent/program"};
  const SubprocessResult r = RunSubprocess(o);
  EXPECT_FALSE(r.started);
  EXPECT_NE(r.error.find("/nonexistent/program"), std::string::npos);
}

TEST(Subprocess, KilledChildReportsSignal) {
  SubprocessOptions o;
  o.argv = {"sh", "-c", "kill -9 $$"};
  const SubprocessResult r = RunSubprocess(o);
  EXPECT_EQ(r.term_signal, 9);
}

}  // namespace
}  // namespace geoalign
