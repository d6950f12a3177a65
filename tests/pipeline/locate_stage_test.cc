// run's locate stage on the `test` synth survey (known truth): photos that
// the reconstruction left out are located on their own and listed in
// cameras.csv with source `photo`; a survey that cannot be reconstructed
// (too few photos registered) has every photo located, with exit 4 and no
// SfM georeference.
#include <algorithm>
#include <filesystem>
#include <set>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "core/json_io.h"
#include "georef/export.h"
#include "georef/geodesy.h"
#include "reconstruct/colmap_model.h"
#include "tests/cli_runner.h"
#include "tests/pipeline/pipeline_fixture.h"

namespace geoalign {
namespace {

namespace fs = std::filesystem;

// Removes the photos `names` from the COLMAP model in `dir` (their track
// elements, and points no longer seen twice), as if COLMAP had not registered them.
void RemoveFromModel(const fs::path& dir, const std::set<std::string>& names) {
  ColmapModel model = ReadColmapModel(dir);
  std::set<uint32_t> ids;
  std::vector<ColmapImage> kept;
  for (const ColmapImage& im : model.images) {
    if (names.count(im.name)) {
      ids.insert(im.image_id);
    } else {
      kept.push_back(im);
    }
  }
  ASSERT_EQ(ids.size(), names.size());
  model.images = kept;
  std::vector<ColmapPoint3D> points;
  std::set<uint64_t> dropped;
  for (ColmapPoint3D p : model.points) {
    std::vector<ColmapTrackElement> track;
    for (const auto& t : p.track)
      if (!ids.count(t.image_id)) track.push_back(t);
    p.track = track;
    if (p.track.size() >= 2) {
      points.push_back(p);
    } else {
      dropped.insert(p.point3D_id);
    }
  }
  model.points = points;
  for (ColmapImage& im : model.images) {
    for (ColmapPoint2D& p : im.points2D) {
      if (p.point3D_id != kInvalidPoint3DId && dropped.count(static_cast<uint64_t>(p.point3D_id)))
        p.point3D_id = kInvalidPoint3DId;
    }
  }
  std::string error;
  ASSERT_TRUE(model.IsConsistent(&error)) << error;
  WriteColmapModelFolderAtomic(model, dir);
}

// Horizontal error (m) of a cameras.csv row against truth.json.
double ErrorM(const Json& truth, const GeolocatedCamera& c) {
  for (const Json& t : truth["images"]) {
    if (t["name"] != c.image) continue;
    const LocalEnu enu(t["lat"].get<double>(), t["lon"].get<double>(), 0.0);
    return enu.EnuFromWgs84(c.lat, c.lon, 0.0).head<2>().norm();
  }
  ADD_FAILURE() << "no truth for " << c.image;
  return 1e9;
}

TEST_F(Pipeline, PhotosTheReconstructionLeftOutAreLocatedOnTheirOwn) {
  ASSERT_EQ(run_.code, 0) << run_.out;
  const fs::path ws = Root() / "ws_left_out";
  fs::remove_all(ws);
  fs::copy(Ws(), ws, fs::copy_options::recursive);
  // Three photos of the flight that COLMAP "did not register": two inside
  // the sequence (anchors on both sides) and the last (one side only).
  const std::set<std::string> left_out = {"img_0005.jpg", "img_0010.jpg", "img_0015.jpg"};
  RemoveFromModel(ws / "model_leveled", left_out);
  const CliResult r = RunCli(RunArgs(Survey() / "images", ws));
  ASSERT_EQ(r.code, 0) << r.out;

  const Json report = ReadJsonFile(ws / "outputs" / "report.json");
  ASSERT_EQ(report["stages"].size(), 6u);
  for (int i = 0; i < 4; ++i) EXPECT_EQ(report["stages"][i]["status"], "skipped (up to date)") << i;
  EXPECT_EQ(report["stages"][4]["stage"], "locate");
  EXPECT_EQ(report["stages"][4]["status"], "done");
  EXPECT_EQ(report["stages"][4]["figures"]["photos_located"], 3);

  const Json truth = ReadJsonFile(Survey() / "truth.json");
  const std::vector<GeolocatedCamera> cams = ReadCamerasCsv((ws / "outputs/cameras.csv").string());
  ASSERT_EQ(cams.size(), truth["images"].size());
  int from_photo = 0;
  for (const GeolocatedCamera& c : cams) {
    EXPECT_EQ(c.source, left_out.count(c.image) ? "photo" : "sfm") << c.image;
    if (c.source != "photo") continue;
    ++from_photo;
    // The fixes of the photo alone: within metres of the truth, their 1-sigma
    // an honest few metres, their height the flight's.
    EXPECT_LT(ErrorM(truth, c), 5.0) << c.image;
    EXPECT_GT(c.sigma_m, 0.3) << c.image;
    EXPECT_LT(c.sigma_m, 5.0) << c.image;
  }
  EXPECT_EQ(from_photo, 3);
  EXPECT_EQ(report["summary"]["cameras_from_photo"], 3);
  EXPECT_EQ(report["summary"]["cameras_from_sfm"], static_cast<int>(cams.size()) - 3);
  EXPECT_NE(report["summary"]["verdict"].get<std::string>().find("3 photos"), std::string::npos)
      << report["summary"].dump();
  // The priors came from the georeferenced SfM cameras around each photo.
  const Json locate = ReadJsonFile(ws / "locate" / "locate.json");
  ASSERT_EQ(locate["photos"].size(), 3u);
  for (const Json& p : locate["photos"]) {
    EXPECT_EQ(p["status"], "ok") << p.dump();
    EXPECT_EQ(p["prior_source"], "anchors") << p["image"];
    EXPECT_EQ(p["camera_source"], "options") << p["image"];  // COLMAP's calibrated camera
  }
  const Json geojson = ReadJsonFile(ws / "outputs" / "cameras.geojson");
  int photo_features = 0;
  for (const Json& f : geojson["features"]) photo_features += f["properties"]["source"] == "photo";
  EXPECT_EQ(photo_features, 3);
}

TEST_F(Pipeline, ASurveyThatCannotBeReconstructedHasEveryPhotoLocated) {
  ASSERT_EQ(synth_.code, 0) << synth_.out;
  // Three photos of the flight and four blank ones (a lens cap, fog): COLMAP
  // registers 3 of 7, too few, and the run falls back to locating each photo.
  const fs::path images = Root() / "mostly_blank";
  fs::remove_all(images);
  fs::create_directories(images);
  for (const char* name : {"img_0001.jpg", "img_0002.jpg", "img_0003.jpg"})
    fs::copy_file(Survey() / "images" / name, images / name);
  for (int i = 0; i < 4; ++i) {
    const cv::Mat blank(480, 640, CV_8UC3, cv::Scalar(90 + 20 * i, 100 + 20 * i, 110 + 20 * i));
    cv::imwrite((images / ("blank_" + std::to_string(i) + ".jpg")).string(), blank);
  }
  const Json truth = ReadJsonFile(Survey() / "truth.json");
  const fs::path ws = Root() / "ws_mostly_blank";
  fs::remove_all(ws);
  // The ground height (a user's --ground-height) gives the photos their scale.
  const CliResult r =
      RunCli(RunArgs(images, ws) + " --ground-height " +
             std::to_string(truth["vertical_datum"]["ground_height_at_origin_m"].get<double>()));
  EXPECT_EQ(r.code, 4) << r.out;
  EXPECT_NE(r.out.find("registered only 3 of 7"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("no SfM georeference: 3 of 7 photos located on their own"),
            std::string::npos)
      << r.out;
  EXPECT_FALSE(fs::exists(ws / "georef.json"));
  EXPECT_FALSE(fs::exists(ws / "outputs" / "ortho.tif"));
  EXPECT_FALSE(fs::exists(ws / "outputs" / "model_geo.ply"));
  const Json report = ReadJsonFile(ws / "outputs" / "report.json");
  EXPECT_EQ(report["status"], "rejected");
  EXPECT_EQ(report["summary"]["photos_georeferenced"], 0);
  EXPECT_EQ(report["summary"]["cameras_from_sfm"], 0);
  EXPECT_EQ(report["summary"]["cameras_from_photo"], 3);
  const std::vector<GeolocatedCamera> cams = ReadCamerasCsv((ws / "outputs/cameras.csv").string());
  ASSERT_EQ(cams.size(), 3u);
  for (const GeolocatedCamera& c : cams) {
    EXPECT_EQ(c.source, "photo");
    EXPECT_EQ(c.image.substr(0, 4), "img_");
    EXPECT_LT(ErrorM(truth, c), 5.0) << c.image;
  }
  // The blank photos are in locate.json, not trusted.
  const Json locate = ReadJsonFile(ws / "locate" / "locate.json");
  EXPECT_EQ(locate["summary"]["num_photos"], 7);
  EXPECT_EQ(locate["summary"]["num_ok"], 3);
  for (const Json& p : locate["photos"]) {
    if (p["image"].get<std::string>().substr(0, 6) != "blank_") continue;
    EXPECT_EQ(p["status"], "rejected");
    EXPECT_NE(p["reason"].get<std::string>().find("blank"), std::string::npos) << p["reason"];
  }
}

}  // namespace
}  // namespace geoalign
