// A trained 3D Gaussian splat model through `run` and `georef` on the `test`
// synth survey: the generated world as splats (synth --splat-spacing) placed
// in the reconstruction's model frame through its cameras' fit to the truth
// (synth/splats.h), as a trainer run on the workspace would give them.
#include "synth/splats.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include <gtest/gtest.h>

#include "core/json_io.h"
#include "core/ply_io.h"
#include "georef/geodesy.h"
#include "tests/cli_runner.h"
#include "tests/pipeline/pipeline_fixture.h"

namespace geoalign {
namespace {

namespace fs = std::filesystem;

// cameras.csv's horizontal errors (m) against truth.json, sorted.
std::vector<double> CameraErrors(const fs::path& csv, const Json& truth) {
  const LocalEnu enu(truth["origin"]["lat"].get<double>(), truth["origin"]["lon"].get<double>(), 0);
  std::map<std::string, Eigen::Vector3d> want;
  for (const auto& t : truth["images"]) {
    want[t["name"].get<std::string>()] =
        enu.EnuFromWgs84(t["lat"].get<double>(), t["lon"].get<double>(), 0);
  }
  std::ifstream in(csv);
  std::string line;
  std::getline(in, line);  // header
  std::vector<double> errors;
  while (std::getline(in, line)) {
    std::stringstream ss(line);
    std::string name, lat, lon;
    std::getline(ss, name, ',');
    std::getline(ss, lat, ',');
    std::getline(ss, lon, ',');
    if (!want.count(name)) continue;
    const Eigen::Vector3d got = enu.EnuFromWgs84(std::stod(lat), std::stod(lon), 0);
    errors.push_back((got - want[name]).head<2>().norm());
  }
  std::sort(errors.begin(), errors.end());
  return errors;
}

TEST_F(Pipeline, RunWithSplatsRendersThemAndExportsThemGeoreferenced) {
  ASSERT_EQ(run_.code, 0) << run_.out;
  ASSERT_TRUE(fs::exists(Survey() / "splats_world.ply")) << "the fixture's synth --splat-spacing";
  const fs::path ws = Root() / "ws_splats";
  fs::remove_all(ws);
  fs::copy(Ws(), ws, fs::copy_options::recursive);
  const fs::path splats = Root() / "splats_model.ply";
  PlaceSplatsInModel(Survey() / "splats_world.ply", Survey() / "truth.json", ws, splats);
  const CliResult r = RunCli(RunArgs(Survey() / "images", ws) + " --splats " + Q(splats));
  ASSERT_EQ(r.code, 0) << r.out;

  const Json georef = ReadJsonFile(ws / "georef.json");
  EXPECT_EQ(georef["render_source"], "splats");
  ASSERT_TRUE(georef.contains("splats"));
  EXPECT_EQ(georef["splats"]["offset"], georef["model_geo_offset"]);
  EXPECT_EQ(ReadJsonFile(ws / "register.json")["query_source"], "splats");
  const Json report = ReadJsonFile(ws / "outputs" / "report.json");
  EXPECT_EQ(report["summary"]["render_source"], "splats");
  EXPECT_EQ(report["stages"][0]["status"], "skipped (up to date)") << "reconstruct reused";

  // Cameras as well as the true orthophoto's route (RunGeoreferencesTheTestSurvey's bounds).
  const Json truth = ReadJsonFile(Survey() / "truth.json");
  const std::vector<double> err = CameraErrors(ws / "outputs" / "cameras.csv", truth);
  ASSERT_GE(err.size(), truth["images"].size() * 9 / 10);
  const double median = err[err.size() / 2];
  std::printf("splats route: camera horizontal error median %.2f m, max %.2f m\n", median,
              err.back());
  EXPECT_LE(median, 2.0);

  // The exported splats where the world put them: world = CRS - origin (truth.json).
  const GaussianSplats world = ReadSplatsPly((Survey() / "splats_world.ply").string());
  const GaussianSplats geo = ReadSplatsPly((ws / "outputs" / "splats_geo.ply").string());
  ASSERT_EQ(geo.size(), world.size());
  const Eigen::Vector3d world_in_crs(truth["origin"]["easting"].get<double>(),
                                     truth["origin"]["northing"].get<double>(),
                                     truth["origin"]["height_m"].get<double>());
  std::vector<double> d;
  for (size_t i = 0; i < geo.size(); i += 97) {
    const Eigen::Vector3d g(geo.positions[3 * i], geo.positions[3 * i + 1],
                            geo.positions[3 * i + 2]);
    const Eigen::Vector3d w(world.positions[3 * i], world.positions[3 * i + 1],
                            world.positions[3 * i + 2]);
    d.push_back(((geo.origin + g) - (world.origin + w + world_in_crs)).head<2>().norm());
  }
  std::sort(d.begin(), d.end());
  std::printf("splats_geo.ply: %zu splats, horizontal error median %.2f m\n", geo.size(),
              d[d.size() / 2]);
  EXPECT_LE(d[d.size() / 2], 2.0);
  EXPECT_TRUE(fs::exists(ws / "outputs" / "splats.glb"));
}

TEST_F(Pipeline, SplatsOfAnotherFrameAreRefusedNamingTheFile) {
  ASSERT_EQ(run_.code, 0) << run_.out;
  ASSERT_TRUE(fs::exists(Survey() / "splats_world.ply"));
  const fs::path ws = Root() / "ws_splats_refused";
  fs::remove_all(ws);
  fs::copy(Ws(), ws, fs::copy_options::recursive);
  // The world frame's splats (metres, truth origin) are not in WS/model's frame.
  const CliResult r =
      RunCli("georef --workspace " + Q(ws) + " --satellite " + Q(Survey() / "satellite.tif") +
             " --splats " + Q(Survey() / "splats_world.ply"));
  EXPECT_EQ(r.code, 3) << r.out;
  EXPECT_NE(r.out.find("splats_world.ply: the splats do not fit"), std::string::npos) << r.out;
  EXPECT_FALSE(fs::exists(ws / "georef.json"));
  // The same file as WS/splats.ply is picked up without --splats, and refused the same way.
  fs::copy_file(Survey() / "splats_world.ply", ws / "splats.ply");
  const CliResult picked =
      RunCli("georef --workspace " + Q(ws) + " --satellite " + Q(Survey() / "satellite.tif"));
  EXPECT_EQ(picked.code, 3) << picked.out;
  EXPECT_NE(picked.out.find((ws / "splats.ply").string() + ": the splats do not fit"),
            std::string::npos)
      << picked.out;
}

}  // namespace
}  // namespace geoalign
