// `geoalign georef` through the CLI: invalid options are usage errors (exit 2)
// before any stage runs.
#include <filesystem>
#include <string>

#include <gtest/gtest.h>

#include "core/file_util.h"
#include "tests/cli_runner.h"

namespace geoalign {
namespace {

namespace fs = std::filesystem;

TEST(GeorefCli, InvalidGeorefOptionExitsTwo) {
  const fs::path d = fs::path(GEOALIGN_TEST_TMP_DIR) / "georef_cli" / "invalid_option";
  fs::remove_all(d);
  fs::create_directories(d / "ws");
  WriteFileAtomic(d / "satellite.tif", "not read: the options are refused first");
  const CliResult r = RunCli("georef --workspace " + (d / "ws").string() + " --satellite " +
                             (d / "satellite.tif").string() + " --ground-height 20000");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_EQ(r.out.rfind("error: ", 0), 0u) << r.out;
  EXPECT_NE(r.out.find("ground_height_m"), std::string::npos) << r.out;
  EXPECT_FALSE(fs::exists(d / "ws" / "nadir.png"));
}

}  // namespace
}  // namespace geoalign
