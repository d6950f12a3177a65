// Where `geoalign synth --preset NAME` finds NAME.json: $GEOALIGN_PRESETS_DIR,
// then <prefix>/share/geoalign/presets beside an installed executable, then
// the source tree's samples/; a missing preset names the folders tried.
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>

#include "core/error.h"
#include "synth/survey.h"
#include "tests/shell_run.h"

namespace geoalign {
namespace {
namespace fs = std::filesystem;

using testing::RunShell;

fs::path FreshDir(const std::string& name) {
  const fs::path d = fs::path(GEOALIGN_TEST_TMP_DIR) / name;
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

void WritePreset(const fs::path& path, uint64_t seed) {
  fs::create_directories(path.parent_path());
  std::ofstream(path) << "{\"seed\": " << seed << "}\n";
}

// Sets an environment variable for one scope.
class ScopedEnv {
 public:
  ScopedEnv(const char* name, const char* value) : name_(name) {
    if (const char* old = std::getenv(name)) old_ = old;
    if (value) {
      setenv(name, value, 1);
    } else {
      unsetenv(name);
    }
  }
  ~ScopedEnv() {
    if (old_.empty()) {
      unsetenv(name_.c_str());
    } else {
      setenv(name_.c_str(), old_.c_str(), 1);
    }
  }

 private:
  std::string name_, old_;
};

TEST(SynthPresets, BuildTreeFindsTheSourceSamples) {
  ScopedEnv env("GEOALIGN_PRESETS_DIR", nullptr);
  for (const char* name : {"test", "demo"}) {
    const fs::path found = FindSynthPreset(name);
    EXPECT_TRUE(fs::equivalent(
        found, fs::path(GEOALIGN_SOURCE_DIR) / "samples" / (std::string(name) + ".json")))
        << found;
  }
}

TEST(SynthPresets, EnvironmentOverrideComesFirst) {
  const fs::path dir = FreshDir("presets_env");
  WritePreset(dir / "test.json", 4242);
  ScopedEnv env("GEOALIGN_PRESETS_DIR", dir.c_str());
  EXPECT_TRUE(fs::equivalent(FindSynthPreset("test"), dir / "test.json"));
  // Not there: the next folders still count.
  EXPECT_TRUE(fs::equivalent(FindSynthPreset("demo"),
                             fs::path(GEOALIGN_SOURCE_DIR) / "samples" / "demo.json"));
}

TEST(SynthPresets, MissingPresetNamesItAndTheFoldersTried) {
  const fs::path dir = FreshDir("presets_missing");
  ScopedEnv env("GEOALIGN_PRESETS_DIR", dir.c_str());
  try {
    FindSynthPreset("nonesuch");
    FAIL() << "no error";
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_EQ(e.code(), ExitCode::kBadInput);
    EXPECT_EQ(m.find('\n'), std::string::npos) << m;
    EXPECT_NE(m.find("nonesuch"), std::string::npos) << m;
    EXPECT_NE(m.find(dir.string()), std::string::npos) << m;
    EXPECT_NE(m.find("share/geoalign/presets"), std::string::npos) << m;
    EXPECT_NE(m.find((fs::path(GEOALIGN_SOURCE_DIR) / "samples").string()), std::string::npos) << m;
  }
  EXPECT_THROW(FindSynthPreset(dir.string() + "/nonesuch.json"), Error);
}

TEST(SynthPresets, CliMissingPresetExitsThreeAndHelpStillWorks) {
  const std::string bin = GEOALIGN_BINARY;
  const testing::ShellResult missing = RunShell(bin + " synth --preset nonesuch --out /tmp/x");
  EXPECT_EQ(missing.code, 3) << missing.out;
  EXPECT_EQ(missing.out.rfind("error: ", 0), 0u) << missing.out;
  EXPECT_NE(missing.out.find("nonesuch"), std::string::npos) << missing.out;
  const testing::ShellResult help = RunShell(bin + " synth --preset nonesuch --help");
  EXPECT_EQ(help.code, 0) << help.out;
  EXPECT_NE(help.out.find("--preset"), std::string::npos) << help.out;
}

// An installed layout: PREFIX/bin/geoalign and the whole program,
// PREFIX/libexec/geoalign/geoalign-full, find PREFIX/share/geoalign/presets
// (before the source tree's samples/).
TEST(SynthPresets, InstalledExecutableFindsThePrefixPresets) {
  const fs::path prefix = FreshDir("presets_prefix");
  const fs::path full =
      fs::path(GEOALIGN_BINARY).parent_path() / "libexec" / "geoalign" / "geoalign-full";
  for (const auto& [from, to] : {std::pair<fs::path, fs::path>{GEOALIGN_BINARY, "bin/geoalign"},
                                 {full, "libexec/geoalign/geoalign-full"}}) {
    fs::create_directories((prefix / to).parent_path());
    std::error_code ec;
    fs::create_hard_link(from, prefix / to, ec);
    if (ec) fs::copy_file(from, prefix / to);
  }
  WritePreset(prefix / "share" / "geoalign" / "presets" / "test.json", 987654321);
  const testing::ShellResult help = RunShell(
      "env -u GEOALIGN_PRESETS_DIR " + (prefix / "bin" / "geoalign").string() + " synth --help");
  EXPECT_EQ(help.code, 0) << help.out;
  EXPECT_NE(help.out.find("987654321"), std::string::npos)
      << help.out;  // the preset's seed as the default
}

}  // namespace
}  // namespace geoalign
