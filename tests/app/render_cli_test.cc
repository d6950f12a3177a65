// `geoalign render`: the contract's flags, IMG.png + IMG.json, exit codes.
#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>

#include "core/json_io.h"
#include "core/ply_io.h"
#include "render/view.h"
#include "tests/cli_runner.h"

namespace geoalign {
namespace {

namespace fs = std::filesystem;

using Result = CliResult;

fs::path TestDir() {
  const fs::path d = fs::path(GEOALIGN_TEST_TMP_DIR) / "render_cli" /
                     ::testing::UnitTest::GetInstance()->current_test_info()->name();
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

TEST(RenderCli, SplatsAndPointsWriteImageAndViewJson) {
  const fs::path d = TestDir();
  GaussianSplats s;
  for (int i = 0; i < 50; ++i) {
    s.positions.insert(s.positions.end(), {0.2f * i, 0.1f * i, 0.0f});
    s.sh.insert(s.sh.end(), {1.0f, 0.0f, -1.0f});
    s.opacity_logit.push_back(3.0f);
    s.log_scales.insert(s.log_scales.end(), {-1.0f, -1.0f, -3.0f});
    s.rotations.insert(s.rotations.end(), {1.0f, 0.0f, 0.0f, 0.0f});
  }
  WriteSplatsPly((d / "s.ply").string(), s);
  const Result r = RunCli("render --splats " + (d / "s.ply").string() +
                          " --center 5,2.5 --gsd 0.05 --width 240 --height 120 --background "
                          "0,0,255 --out " +
                          (d / "img.png").string());
  ASSERT_EQ(r.code, 0) << r.out;
  ASSERT_TRUE(fs::exists(d / "img.png"));
  const NadirView v = ReadNadirViewJson((d / "img.json").string());
  EXPECT_EQ(v.width, 240);
  EXPECT_EQ(v.height, 120);
  EXPECT_DOUBLE_EQ(v.gsd, 0.05);
  const Json j = ReadJsonFile(d / "img.json");
  EXPECT_EQ(j["source"], "splats");
  EXPECT_DOUBLE_EQ(j["model_from_pixel"][0][2].get<double>(), 5 - 6 + 0.025);

  PointCloud pc;
  for (int i = 0; i < 100; ++i) {
    pc.positions.emplace_back(i % 10, i / 10, 0.0);
    pc.colors.emplace_back(10, 200, 30);
  }
  WritePointsPly((d / "p.ply").string(), pc);
  const Result p =
      RunCli("render --points " + (d / "p.ply").string() + " --out " + (d / "pts.png").string());
  ASSERT_EQ(p.code, 0) << p.out;
  const NadirView pv = ReadNadirViewJson((d / "pts.json").string());
  EXPECT_EQ(std::max(pv.width, pv.height), 2048);  // covers the extent
}

TEST(RenderCli, BadInputAndUsageExitCodes) {
  const fs::path d = TestDir();
  std::ofstream(d / "bad.ply") << "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n"
                                  "end_header\n1\n";
  Result r =
      RunCli("render --splats " + (d / "bad.ply").string() + " --out " + (d / "o.png").string());
  EXPECT_EQ(r.code, 3) << r.out;
  EXPECT_NE(r.out.find("missing property 'y'"), std::string::npos) << r.out;
  EXPECT_FALSE(fs::exists(d / "o.png"));
  r = RunCli("render --splats " + (d / "bad.ply").string() + " --center 5 --out " +
             (d / "o.png").string());
  EXPECT_EQ(r.code, 2) << r.out;
  r = RunCli("render --out " + (d / "o.png").string());
  EXPECT_EQ(r.code, 2) << r.out;
  r = RunCli("render --workspace " + (d / "nowhere").string() + " --out " + (d / "o.png").string());
  EXPECT_EQ(r.code, 3) << r.out;
}

}  // namespace
}  // namespace geoalign
