// The readers of what reconstruct leaves in a workspace: level.json and
// reconstruct.json's gps_prior block (one reader each; georef and the
// pipeline use these).
#include "reconstruct/workspace.h"

#include <functional>

#include <gtest/gtest.h>

#include "core/error.h"
#include "core/file_util.h"
#include "reconstruct/gps_prior.h"
#include "test_support.h"
#include "tests/expect_bad_input.h"

namespace geoalign {
namespace {
namespace fs = std::filesystem;

using testing::ExpectBadInput;

// (Moved from tests/georef when georef stopped reading level.json and
// reconstruct.json itself.)
TEST(ReadLevelJson, BadFilesAreBadInputNamingTheFile) {
  const fs::path dir = testing::FreshTmp("level_bad");
  const std::string missing = (dir / "level.json").string();
  ExpectBadInput([&] { ReadLevelJson(missing); }, missing, "cannot read");
  const std::string level = (dir / "level2.json").string();
  WriteFileAtomic(level, R"({"leveled_from_model": [[1, 0, 0], [0, 1, 0]]})");
  ExpectBadInput([&] { ReadLevelJson(level); }, level, "leveled_from_model");
  const std::string recon = (dir / "reconstruct.json").string();
  WriteFileAtomic(recon, R"({"gps_prior": null})");
  EXPECT_FALSE(ReadGpsPriorJson(recon).has_value());
}

TEST(ReadLevelJson, ReadsTheSimilarityAndThePlane) {
  const fs::path dir = testing::FreshTmp("level_ok");
  const std::string level = (dir / "level.json").string();
  WriteFileAtomic(
      level, R"({"leveled_from_model": [[2, 0, 0, 1], [0, 2, 0, 2], [0, 0, 2, 3], [0, 0, 0, 1]],
                            "plane": [0, 0, 1, -4]})");
  const LevelFile l = ReadLevelJson(level);
  EXPECT_NEAR(l.leveled_from_model.scale, 2.0, 1e-12);
  EXPECT_LT((l.leveled_from_model * Eigen::Vector3d(1, 1, 1) - Eigen::Vector3d(3, 4, 5)).norm(),
            1e-12);
  ASSERT_TRUE(l.plane_in_model.has_value());
  EXPECT_EQ(*l.plane_in_model, Eigen::Vector4d(0, 0, 1, -4));
  WriteFileAtomic(
      level, R"({"leveled_from_model": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 1, 1]]})");
  ExpectBadInput([&] { ReadLevelJson(level); }, level, "last row");
}

TEST(GpsPriorJson, RoundTripsWhatGeorefAndRegisterUse) {
  GpsPriorReport r;
  r.success = true;
  r.enu_from_leveled =
      Sim3(1.7, Eigen::Quaterniond(Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitZ())),
           Eigen::Vector3d(1, 2, 3));
  r.origin_lat_deg = 50.8;
  r.origin_lon_deg = -0.1;
  r.origin_h_m = 40;
  r.heading_deg = 23;
  r.rms_residual_m = 2.5;
  r.camera_mean_leveled = Eigen::Vector3d(0, 0, 30);
  r.camera_mean_enu = Eigen::Vector3d(1, 1, 90);
  r.height_datum = "dji_relative_altitude";
  const std::optional<GpsPriorReport> g = GpsPriorReportFromJson(JsonFromGpsPriorReport(r));
  ASSERT_TRUE(g.has_value());
  EXPECT_NEAR(g->enu_from_leveled.scale, 1.7, 1e-12);
  EXPECT_LT(g->enu_from_leveled.rotation.angularDistance(r.enu_from_leveled.rotation), 1e-12);
  EXPECT_EQ(g->origin_lat_deg, 50.8);
  EXPECT_EQ(g->origin_h_m, 40);
  EXPECT_EQ(g->heading_deg, 23);
  EXPECT_EQ(g->rms_residual_m, 2.5);
  EXPECT_TRUE(g->has_camera_means);
  EXPECT_EQ(g->camera_mean_enu, r.camera_mean_enu);
  EXPECT_EQ(g->height_datum, "dji_relative_altitude");
  r.success = false;
  EXPECT_FALSE(GpsPriorReportFromJson(JsonFromGpsPriorReport(r)).has_value());
  EXPECT_THROW(GpsPriorReportFromJson(Json{{"status", "ok"}}), std::invalid_argument);
}

}  // namespace
}  // namespace geoalign
