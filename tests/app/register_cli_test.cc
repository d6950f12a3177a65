// `geoalign register` end to end: GeoTIFFs in EPSG:4326, 3857 and a UTM zone
// give the right lat/lon for the query centre; REG.json fields and the
// overlay; exit 3 for corrupt or non-georeferenced rasters, exit 4 for a
// query from elsewhere.
#include <sys/wait.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "core/json_io.h"
#include "georef/geodesy.h"
#include "georef/raster.h"
#include "register/image_util.h"
#include "register/memory_raster.h"
#include "tests/cli_runner.h"

namespace geoalign {
namespace {

namespace fs = std::filesystem;

using Result = CliResult;

fs::path TmpDir(const std::string& name) {
  const fs::path d = fs::path(GEOALIGN_TEST_TMP_DIR) / ("register_cli_" + name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

const cv::Mat& Texture() {
  static const cv::Mat t = ProceduralTexture(900, 800, 11);
  return t;
}

// Writes the texture as a GeoTIFF and a query PNG (with alpha) whose centre
// lands on satellite pixel `centre`; returns the query path.
std::string MakeCase(const fs::path& dir, const GeoTransform& gt, const std::string& crs,
                     const Eigen::Vector2d& centre, double rotation_ccw_deg, double scale) {
  WriteGeoTiff((dir / "sat.tif").string(), ImageU8FromMat(Texture()), gt, crs);
  const int q = 400;
  Sim2 truth(scale, RadFromDeg(-rotation_ccw_deg), Eigen::Vector2d::Zero());
  truth.translation = centre - truth * Eigen::Vector2d((q - 1) / 2.0, (q - 1) / 2.0);
  cv::Mat img, mask;
  CutQuery(Texture(), truth, q, q, &img, &mask);
  std::vector<cv::Mat> planes;
  cv::split(img, planes);
  planes.push_back(mask);
  cv::Mat bgra;
  cv::merge(planes, bgra);
  const std::string path = (dir / "query.png").string();
  cv::imwrite(path, bgra);
  return path;
}

double MetresBetween(double lat1, double lon1, double lat2, double lon2) {
  const double kR = 6371008.8, d2r = M_PI / 180;
  const double x = (lon2 - lon1) * d2r * std::cos(0.5 * (lat1 + lat2) * d2r);
  const double y = (lat2 - lat1) * d2r;
  return kR * std::hypot(x, y);
}

// Pixel centre (x, y) -> CRS with a north-up geotransform (corner convention).
Eigen::Vector2d CrsOf(const GeoTransform& gt, const Eigen::Vector2d& px) {
  return Eigen::Vector2d(gt[0] + (px.x() + 0.5) * gt[1], gt[3] + (px.y() + 0.5) * gt[5]);
}

void CheckCentre(const fs::path& dir, double expected_lat, double expected_lon, double gsd_m,
                 int epsg) {
  const Json j = ReadJsonFile(dir / "REG.json");
  ASSERT_EQ(j["status"], "ok") << j.dump();
  EXPECT_EQ(j["center"]["epsg"].get<int>(), epsg);
  const double err = MetresBetween(j["center"]["lat"].get<double>(),
                                   j["center"]["lon"].get<double>(), expected_lat, expected_lon);
  EXPECT_LT(err, 1.5 * gsd_m) << "centre off by " << err << " m";
}

TEST(RegisterCli, Epsg4326GivesTheRightLatLon) {
  const fs::path dir = TmpDir("4326");
  const GeoTransform gt = {22.46, 2.5e-6, 0, 60.404, 0, -1.25e-6};  // ~0.14 m x 0.14 m
  const Eigen::Vector2d c(420.3, 390.8);
  const std::string q = MakeCase(dir, gt, "EPSG:4326", c, 48.0, 0.8);
  const Result r = RunCli("register --quiet --query " + q + " --satellite " +
                          (dir / "sat.tif").string() + " --out " + (dir / "REG.json").string());
  ASSERT_EQ(r.code, 0) << r.out;
  const Eigen::Vector2d ll = CrsOf(gt, c);
  CheckCentre(dir, ll.y(), ll.x(), 0.14, 4326);
  // The contract's fields are all there, and the overlay beside REG.json.
  const Json j = ReadJsonFile(dir / "REG.json");
  for (const char* k : {"status", "reason", "satellite_from_query", "scale", "rotation_deg",
                        "num_matches", "num_inliers", "inlier_ratio", "confidence", "residual_px",
                        "center", "hypotheses", "time_s"}) {
    EXPECT_TRUE(j.contains(k)) << k;
  }
  for (const char* k : {"x", "y", "lat", "lon", "crs_x", "crs_y", "epsg"})
    EXPECT_TRUE(j["center"].contains(k)) << k;
  EXPECT_NEAR(j["rotation_deg"].get<double>(), 48.0, 0.2);
  EXPECT_NEAR(j["scale"].get<double>(), 0.8, 0.005);
  EXPECT_TRUE(j["hypotheses"][0].contains("rotation_deg"));
  EXPECT_TRUE(j["hypotheses"][0].contains("num_inliers"));
  EXPECT_TRUE(fs::exists(dir / "REG.overlay.jpg"));
  EXPECT_EQ(j["overlay"], "REG.overlay.jpg");
}

TEST(RegisterCli, WebMercatorGivesTheRightLatLon) {
  const fs::path dir = TmpDir("3857");
  const GeoTransform gt = {-12010397.38, 0.597164283, 0, 4720292.24, 0, -0.597164283};
  const Eigen::Vector2d c(510.0, 333.5);
  const std::string q = MakeCase(dir, gt, "EPSG:3857", c, 300.0, 0.6);
  const Result r =
      RunCli("register --quiet --query " + q + " --satellite " + (dir / "sat.tif").string() +
             " --out " + (dir / "REG.json").string() + " --yaw-deg 60 --yaw-tolerance-deg 5");
  ASSERT_EQ(r.code, 0) << r.out;
  const Eigen::Vector2d m = CrsOf(gt, c);
  const double kR = 6378137.0;
  const double lon = m.x() / kR * 180 / M_PI;
  const double lat = std::atan(std::sinh(m.y() / kR)) * 180 / M_PI;
  CheckCentre(dir, lat, lon, 0.47, 3857);
  const Json j = ReadJsonFile(dir / "REG.json");
  EXPECT_NEAR(j["yaw_deg"].get<double>(), 60.0, 0.3);
}

TEST(RegisterCli, UtmZoneGivesTheRightLatLon) {
  const fs::path dir = TmpDir("utm");
  const GeoTransform gt = {485900.0, 1.0, 0, 5209247.0, 0, -1.0};
  const Eigen::Vector2d c(300.0, 450.0);
  const std::string q = MakeCase(dir, gt, "EPSG:26914", c, 170.0, 0.5);
  const Result r =
      RunCli("register --quiet --query " + q + " --satellite " + (dir / "sat.tif").string() +
             " --out " + (dir / "REG.json").string() + " --query-gsd 0.5");
  ASSERT_EQ(r.code, 0) << r.out;
  const Eigen::Vector2d en = CrsOf(gt, c);
  // NAD83 and WGS84 differ by about a metre here; the zone's own inverse is the reference.
  const Eigen::Vector2d ll = Wgs84FromUtm(en, UtmZone{14, true});
  CheckCentre(dir, ll.x(), ll.y(), 1.0 + 1.0, 26914);
}

TEST(RegisterCli, QueryFromElsewhereIsRejectedWithExit4) {
  const fs::path dir = TmpDir("elsewhere");
  const GeoTransform gt = {485900.0, 1.0, 0, 5209247.0, 0, -1.0};
  MakeCase(dir, gt, "EPSG:32614", Eigen::Vector2d(400, 400), 0, 1);
  const cv::Mat other = ProceduralTexture(500, 500, 12345);
  cv::imwrite((dir / "other.png").string(), other(cv::Rect(50, 50, 400, 400)));
  const Result r =
      RunCli("register --quiet --query " + (dir / "other.png").string() + " --satellite " +
             (dir / "sat.tif").string() + " --out " + (dir / "REG.json").string());
  EXPECT_EQ(r.code, 4) << r.out;
  EXPECT_NE(r.out.find("error: "), std::string::npos) << r.out;
  const Json j = ReadJsonFile(dir / "REG.json");
  EXPECT_EQ(j["status"], "rejected");
  EXPECT_FALSE(j["reason"].get<std::string>().empty());
  EXPECT_TRUE(j["center"].is_null());
  EXPECT_TRUE(j["satellite_from_query"].is_null());
}

// A real failure kept as data: the nadir render (tests/data/small_flight_render.png)
// of a COLMAP model of a 9-photo flight 40 m up without GPS (bench_pipeline's
// fp130-h40-n9-sat05-nogps, seed 203; synth seed 218 makes its 0.5 m
// satellite again, byte for byte). Its footprint is ~130 satellite pixels,
// a scale of 0.08; the features do not find it, and the dense stage's best
// pose sat at 0.33 with a field agreement of 0.11 and a significance of 7.4
// from its many samples, which the gate accepted (cameras 77 m off). It must
// be refused, or right.
TEST(RegisterCli, AFaintDensePoseAtAWrongScaleIsRefused) {
  const fs::path dir = TmpDir("small_flight");
  const Result synth = RunCli(
      "synth --preset test --satellite-gsd 0.5 --satellite-extent 12 --altitude-noise-m 0.4 "
      "--altitude 40 --num-images 9 --gps none --seed 218 --out '" +
      (dir / "survey").string() + "'");
  ASSERT_EQ(synth.code, 0) << synth.out;
  const fs::path query =
      fs::path(GEOALIGN_SOURCE_DIR) / "tests" / "data" / "small_flight_render.png";
  const Result r = RunCli("register --no-index-cache --query '" + query.string() +
                          "' --satellite '" + (dir / "survey" / "satellite.tif").string() +
                          "' --out '" + (dir / "reg.json").string() + "'");
  const Json reg = ReadJsonFile(dir / "reg.json");
  if (r.code == 0) {
    // Right: the flight's 64 m over 0.5 m pixels from a 1600 px render.
    const Json truth = ReadJsonFile(dir / "survey" / "truth.json");
    const double footprint_px = 2 * truth["flight"]["half_extent_m"].get<double>() /
                                truth["satellite"]["gsd_m"].get<double>();
    EXPECT_NEAR(reg["scale"].get<double>(), footprint_px / 1600.0, 0.3 * footprint_px / 1600.0)
        << reg.dump();
    return;
  }
  EXPECT_EQ(r.code, 4) << r.out;
  EXPECT_EQ(reg["status"], "rejected");
  EXPECT_NE(reg["reason"].get<std::string>().find("dense stage"), std::string::npos)
      << reg["reason"];
}

TEST(RegisterCli, CorruptOrNonGeoreferencedRasterIsExit3) {
  const fs::path dir = TmpDir("bad");
  cv::imwrite((dir / "query.png").string(), Texture()(cv::Rect(0, 0, 300, 300)));
  {
    std::ofstream f(dir / "corrupt.tif", std::ios::binary);
    f << "II*\0this is not a tiff at all";
  }
  Result r = RunCli("register --quiet --query " + (dir / "query.png").string() + " --satellite " +
                    (dir / "corrupt.tif").string() + " --out " + (dir / "REG.json").string());
  EXPECT_EQ(r.code, 3) << r.out;
  EXPECT_EQ(r.out.rfind("error: ", 0), 0u) << r.out;
  EXPECT_NE(r.out.find("corrupt.tif"), std::string::npos) << r.out;
  cv::imwrite((dir / "plain.png").string(), Texture());
  r = RunCli("register --quiet --query " + (dir / "query.png").string() + " --satellite " +
             (dir / "plain.png").string() + " --out " + (dir / "REG.json").string());
  EXPECT_EQ(r.code, 3) << r.out;
  EXPECT_NE(r.out.find("plain.png"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("georeferenced"), std::string::npos) << r.out;
  EXPECT_FALSE(fs::exists(dir / "REG.json"));
  // A corrupt query is exit 3 too.
  {
    std::ofstream f(dir / "broken.png", std::ios::binary);
    f << "\x89PNG garbage";
  }
  r = RunCli("register --quiet --query " + (dir / "broken.png").string() + " --satellite " +
             (dir / "plain.png").string() + " --out " + (dir / "REG.json").string());
  EXPECT_EQ(r.code, 3) << r.out;
  EXPECT_NE(r.out.find("broken.png"), std::string::npos) << r.out;
}

}  // namespace
}  // namespace geoalign
