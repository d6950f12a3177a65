// The locate stage of `run`: the photos the reconstruction left out, each
// located on its own (locate/) against the satellite with the calibrated
// camera, the georef's vertical reference and the georeferenced SfM cameras
// around it in capture order as its prior; and, when the reconstruction
// fails, every photo (no SfM georeference). Writes WS/locate/ (locate's own
// files: locations.csv, locations.geojson, locate.json, report.html).
#include <algorithm>
#include <map>
#include <memory>
#include <set>

#include "core/file_util.h"
#include "core/options.h"
#include "georef/apply.h"
#include "georef/dem.h"
#include "georef/export.h"
#include "georef/raster.h"
#include "locate/locate.h"
#include "locate/locate_io.h"
#include "pipeline/pipeline_stages.h"
#include "reconstruct/workspace.h"

namespace geoalign {

namespace fs = std::filesystem;

namespace {

// locate's options for the pipeline's: the same registration, priors and threads.
LocateOptions LocateOptionsFor(const PipelineOptions& o) {
  LocateOptions l;
  l.registration = o.registration;
  l.registration.features.num_threads = o.num_threads;
  l.use_gps_prior = o.use_gps_prior;
  if (o.prior_lat) {
    l.prior_lat = o.prior_lat;
    l.prior_lon = o.prior_lon;
    l.prior_radius_m = o.prior_radius_m;
  }
  l.ground_height_m = o.ground_height_m;
  return l;
}

// The camera most of the model's photos share (COLMAP's calibration).
void UseCalibratedCamera(const std::vector<PosedImage>& images, LocateOptions* l) {
  std::map<int, int> uses;
  for (const PosedImage& im : images) ++uses[im.camera.camera_id];
  const auto most = std::max_element(
      uses.begin(), uses.end(), [](const auto& a, const auto& b) { return a.second < b.second; });
  if (most == uses.end()) return;
  for (const PosedImage& im : images) {
    if (im.camera.camera_id != most->first) continue;
    l->camera_model = CameraModelName(im.camera.model);
    l->camera_params = im.camera.params;
    l->camera_width = im.camera.width;
    l->camera_height = im.camera.height;
    return;
  }
}

std::unique_ptr<DemRaster> OpenDem(const PipelineOptions& o) {
  if (o.dem.empty()) return nullptr;
  DemOptions dem_options;
  dem_options.vertical = o.dem_vertical;
  return DemRaster::Open(o.dem, dem_options);
}

Json LocateFigures(const LocateReport& r, int num_in_model) {
  Json f;
  f["photos_in_model"] = num_in_model;
  f["photos_located"] = static_cast<int>(r.photos.size());
  f["ok"] = r.num_ok;
  f["rejected"] = r.num_rejected;
  f["failed"] = r.num_failed;
  f["time_s"] = r.time_s;
  return f;
}

}  // namespace

std::vector<GeolocatedCamera> SfmCameras(const fs::path& ws, const GeorefResult& g) {
  const LeveledWorkspace lw = LoadLeveledWorkspace(ws);
  std::vector<PosedImage> images = lw.images;
  TransformPosedImages(g.leveled_from_model.Inverse(), &images);
  return GeolocateCameras(images, g);
}

std::vector<GeolocatedCamera> LocatedCameras(const fs::path& locate_json, const GeorefResult* g) {
  std::vector<GeolocatedCamera> cameras;
  std::error_code ec;
  if (!fs::exists(locate_json, ec)) return cameras;
  for (const LocateFix& f : ReadLocateJson(locate_json)) {
    if (!f.ok() || !f.alt_m) continue;
    GeolocatedCamera c;
    c.image = f.image;
    c.lat = f.lat;
    c.lon = f.lon;
    c.alt_m = *f.alt_m;
    c.yaw_deg = f.yaw_deg;
    c.sigma_m = f.sigma_m;
    c.source = "photo";
    if (g) c.enu = g->Enu().EnuFromWgs84(c.lat, c.lon, c.alt_m);
    cameras.push_back(std::move(c));
  }
  return cameras;
}

Json LocateStageOptionsJson(const PipelineOptions& o) {
  Json j = LocateOptionsToJson(LocateOptionsFor(o));
  j["dem"] = o.dem;
  j["dem_vertical"] = o.dem_vertical;
  return j;
}

Json RunLocateStage(const PipelineOptions& o, const fs::path& satellite, const fs::path& ws,
                    const ProgressCallback& progress) {
  const GeorefResult g = ReadGeorefJson((ws / "georef.json").string());
  const LeveledWorkspace lw = LoadLeveledWorkspace(ws);
  LocateOptions options = LocateOptionsFor(o);
  // The register stage's satellite index, read back rather than rebuilt.
  if (!o.index_cache_dir.empty()) options.index_cache = {o.index_cache_dir, satellite.string()};
  UseCalibratedCamera(lw.images, &options);
  const std::unique_ptr<DemRaster> dem = OpenDem(o);
  if (!dem && !options.ground_height_m && g.vertical_reference != "none")
    options.ground_height_m = g.ground_height_m;
  ThrowIfInvalid(options, "locate options");

  std::set<std::string> in_model;
  for (const PosedImage& im : lw.images) in_model.insert(im.name);
  std::vector<fs::path> left_out;
  for (const fs::path& p : ListPhotos(lw.images_dir)) {
    if (!in_model.count(p.filename().string())) left_out.push_back(p);
  }
  std::vector<AnchorFix> anchors;
  for (const GeolocatedCamera& c : SfmCameras(ws, g)) {
    anchors.push_back({fs::path(lw.images_dir) / c.image, {c.lat, c.lon}, c.alt_m, c.yaw_deg});
  }
  const auto raster = GeoRaster::Open(satellite.string());
  LocateReport report;
  if (!left_out.empty())
    report = LocatePhotos(left_out, *raster, dem.get(), options, progress, anchors);
  WriteLocateOutputs(ws / "locate", report, *raster, dem.get(), options);
  return LocateFigures(report, static_cast<int>(lw.images.size()));
}

Json LocateEveryPhoto(const PipelineOptions& o, const fs::path& images_dir,
                      const fs::path& satellite, const fs::path& ws,
                      const ProgressCallback& progress) {
  LocateOptions options = LocateOptionsFor(o);
  // The register stage's satellite index, read back rather than rebuilt.
  if (!o.index_cache_dir.empty()) options.index_cache = {o.index_cache_dir, satellite.string()};
  const std::unique_ptr<DemRaster> dem = OpenDem(o);
  ThrowIfInvalid(options, "locate options");
  const auto raster = GeoRaster::Open(satellite.string());
  const LocateReport report =
      LocatePhotos(ListPhotos(images_dir), *raster, dem.get(), options, progress);
  WriteLocateOutputs(ws / "locate", report, *raster, dem.get(), options);
  const std::vector<GeolocatedCamera> cameras =
      LocatedCameras(ws / "locate" / "locate.json", nullptr);
  const fs::path out = ws / "outputs";
  fs::create_directories(out);
  WriteCamerasCsv((out / "cameras.csv").string(), cameras);
  WriteCamerasGeoJson((out / "cameras.geojson").string(), cameras);
  Json f = LocateFigures(report, 0);
  f["cameras"] = static_cast<int>(cameras.size());
  return f;
}

}  // namespace geoalign
