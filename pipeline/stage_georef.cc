// The georef and export stages: WS/georef.json, then WS/outputs/.
#include <cmath>
#include <cstring>
#include <optional>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "core/gimbal.h"
#include "core/nadir_view.h"
#include "core/options.h"
#include "core/ply_io.h"
#include "georef/apply.h"
#include "georef/export.h"
#include "georef/georef.h"
#include "georef/raster.h"
#include "georef/splats_export.h"
#include "pipeline/pipeline_stages.h"
#include "pipeline/splats_input.h"
#include "reconstruct/exif.h"
#include "reconstruct/gps_prior.h"
#include "reconstruct/workspace.h"

namespace geoalign {

namespace fs = std::filesystem;

Json GeorefStageOptionsJson(const PipelineOptions& o) {
  return {{"epsg", o.epsg},
          {"ground_height_m", o.ground_height_m ? Json(*o.ground_height_m) : Json()},
          {"dem", o.dem},
          {"dem_vertical", o.dem_vertical},
          {"dem_tilt", o.dem_tilt}};
}

namespace {

std::optional<GpsPrior> GpsPriorForGeoref(const std::string& reconstruct_json) {
  const std::optional<GpsPriorReport> r = ReadGpsPriorJson(reconstruct_json);
  if (!r) return std::nullopt;
  GpsPrior p;
  p.enu_from_leveled = r->enu_from_leveled;
  p.origin_lat = r->origin_lat_deg;
  p.origin_lon = r->origin_lon_deg;
  p.origin_h = r->origin_h_m;
  p.height_datum = r->height_datum;
  p.scale_sigma_rel = r->scale_sigma_rel;
  if (r->has_camera_means) {
    p.camera_mean_leveled = r->camera_mean_leveled;
    p.camera_mean_enu = r->camera_mean_enu;
  }
  return p;
}

// reconstruct.json `distortion`: `camera_spread_sigma_rel` (nullopt for a
// model profiled before it existed or not profiled), `spread_per_k1` and
// `dome_per_k1` (0 when absent).
void ReadCameraSpreadProfile(const std::string& reconstruct_json, GeorefInputs* in) {
  const Json j = ReadJsonFile(reconstruct_json);
  if (!j.contains("distortion") || !j["distortion"].is_object()) return;
  const Json& d = j["distortion"];
  if (!d.contains("camera_spread_sigma_rel") || d["camera_spread_sigma_rel"].is_null()) return;
  const Json& v = d["camera_spread_sigma_rel"];
  if (!v.is_number() || !(v.get<double>() >= 0.0 && v.get<double>() <= 1.0)) {
    throw BadInput(reconstruct_json, "distortion.camera_spread_sigma_rel must be in [0, 1]");
  }
  in->camera_spread_sigma_rel = v.get<double>();
  for (const auto& [key, out] :
       {std::pair<const char*, double*>{"spread_per_k1", &in->spread_per_k1},
        {"dome_per_k1", &in->dome_per_k1}}) {
    if (!d.contains(key) || d[key].is_null()) continue;
    if (!d[key].is_number() || !std::isfinite(d[key].get<double>())) {
      throw BadInput(reconstruct_json, std::string("distortion.") + key + " must be a number");
    }
    *out = d[key].get<double>();
  }
}

// Gravity's up in the photo's camera frame from its DJI gimbal pitch and
// roll (none when the photo is gone or has no gimbal record).
std::optional<Eigen::Vector3d> GimbalUpInCamera(const std::string& photo) {
  std::string error;
  const std::optional<ImageMetadata> m = ReadImageMetadata(photo, &error);
  if (!m || !m->gimbal_pitch_deg || !m->gimbal_roll_deg) return std::nullopt;
  GimbalAngles a;
  a.yaw_deg = m->gimbal_yaw_deg.value_or(0.0);
  a.pitch_deg = *m->gimbal_pitch_deg;
  a.roll_deg = *m->gimbal_roll_deg;
  return -DownInCamera(a);
}

// The leveled model's points (the DEM's gravity cue, the ground under the
// photos) and photos (their leans, the cameras' mean: the spread's centre).
void AddLeveledModel(const LeveledWorkspace& leveled, GeorefInputs* in) {
  const PointCloud& points = leveled.points;
  in->points_leveled.reserve(points.size());
  for (const Eigen::Vector3d& p : points.positions) in->points_leveled.push_back(points.origin + p);
  if (leveled.images.empty()) return;
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  in->cameras_leveled.reserve(leveled.images.size());
  for (const PosedImage& im : leveled.images) {
    LeaningCamera c;
    c.center_leveled = CameraCenter(im);
    c.leveled_from_camera = im.cam_from_world.rotation.conjugate().toRotationMatrix();
    c.gimbal_up_in_camera = GimbalUpInCamera(im.path);
    in->cameras_leveled.push_back(c);
    mean += c.center_leveled.head<2>();
  }
  in->cameras_mean_leveled = mean / static_cast<double>(leveled.images.size());
}

}  // namespace

GeorefInputs ReadGeorefInputs(const std::string& level_json, const std::string& nadir_json,
                              const std::string& register_json,
                              const std::string& reconstruct_json) {
  GeorefInputs in;
  const LevelFile level = ReadLevelJson(level_json);
  in.leveled_from_model = level.leveled_from_model;
  in.tilt_sigma_deg = level.tilt_sigma_deg;
  in.tilt_source = level.up_source;
  std::string frame;
  in.nadir = ReadNadirViewJson(nadir_json, &frame);
  if (frame != "leveled") {
    throw BadInput(nadir_json, "the render is in the '" + frame +
                                   "' frame; georef needs a render of the leveled model");
  }
  in.registration = ReadRegistrationJson(register_json);
  std::error_code ec;
  if (!reconstruct_json.empty() && fs::exists(reconstruct_json, ec)) {
    in.gps_prior = GpsPriorForGeoref(reconstruct_json);
    ReadCameraSpreadProfile(reconstruct_json, &in);
  }
  return in;
}

GeorefOptions GeorefOptionsFor(const PipelineOptions& o) {
  GeorefOptions options;
  options.output_epsg = o.epsg;
  options.ground_height_m = o.ground_height_m;
  options.dem_tilt.enabled = o.dem_tilt;
  return options;
}

Json RunGeorefStage(const PipelineOptions& o, const fs::path& satellite, const fs::path& ws,
                    const ProgressCallback& progress) {
  const GeorefOptions options = GeorefOptionsFor(o);
  ThrowIfInvalid(options, "georef options");
  const auto raster = GeoRaster::Open(satellite.string());
  GeorefInputs inputs =
      ReadGeorefInputs((ws / "level.json").string(), (ws / "nadir.json").string(),
                       (ws / "register.json").string(), (ws / "reconstruct.json").string());
  if (!o.dem.empty()) {
    DemOptions dem_options;
    dem_options.vertical = o.dem_vertical;
    inputs.dem = DemRaster::Open(o.dem, dem_options);
  }
  std::error_code ec;
  if (fs::exists(ws / "model_leveled", ec)) AddLeveledModel(LoadLeveledWorkspace(ws), &inputs);
  const GeorefResult r = ComputeGeoref(inputs, *raster, options);
  Json effective = JsonFromGeorefOptions(options);
  effective["dem"] = o.dem;
  effective["dem_vertical"] = o.dem_vertical;
  Json j = GeorefJsonFromResult(r);
  j["options"] = effective;
  std::string source;
  ReadNadirViewJson((ws / "nadir.json").string(), nullptr, &source);
  j["render_source"] = source;
  const std::string splats = SplatsForWorkspace(o.splats, ws);
  if (source == "splats" && !splats.empty()) j["splats"] = SplatsGeorefJson(splats, r);
  WriteJsonFileAtomic(ws / "georef.json", j);
  ReportProgress(progress, "georef", 1, 1);
  Json f;
  f["epsg"] = r.epsg;
  f["crs"] = r.crs_name;
  f["origin_lat"] = r.origin_lat;
  f["origin_lon"] = r.origin_lon;
  f["scale_m_per_unit"] = r.scale_m_per_unit;
  f["ground_gsd_m"] = r.ground_gsd_m;
  f["render_yaw_deg"] = r.render_yaw_deg;
  f["vertical_reference"] = r.vertical_reference;
  f["ground_height_m"] = r.ground_height_m;
  f["crs_fit_residual_m"] = r.crs_fit_residual_m;
  return f;
}

Json SplatsGeorefJson(const std::string& splats_path, const GeorefResult& g) {
  std::error_code ec;
  const fs::path abs = fs::absolute(splats_path, ec);
  return {{"source", ec ? splats_path : abs.string()},
          {"frame", "model"},
          {"ply", "outputs/splats_geo.ply"},
          {"gltf", "outputs/splats.glb"},
          {"epsg", g.epsg},
          {"crs", "EPSG:" + std::to_string(g.epsg)},
          {"offset", {g.crs_offset.x(), g.crs_offset.y(), g.crs_offset.z()}},
          {"vertical", "metres above the WGS84 ellipsoid"}};
}

std::vector<fs::path> ExportOutputs(const fs::path& dir, bool with_splats) {
  std::vector<fs::path> files = {dir / "cameras.csv", dir / "cameras.geojson",
                                 dir / "footprint.geojson", dir / "ortho.tif",
                                 dir / "model_geo.ply"};
  if (with_splats) {
    files.push_back(dir / "splats_geo.ply");
    files.push_back(dir / "splats.glb");
  }
  return files;
}

Json RunExportStage(const PipelineOptions& o, const fs::path&, const fs::path& ws,
                    const ProgressCallback& progress) {
  const GeorefResult g = ReadGeorefJson((ws / "georef.json").string());
  const LeveledWorkspace lw = LoadLeveledWorkspace(ws);
  const Sim3 model_from_leveled = g.leveled_from_model.Inverse();
  const fs::path out = ws / "outputs";
  fs::create_directories(out);

  // The model's cameras, then the photos it left out that locate fixed.
  std::vector<GeolocatedCamera> cameras = SfmCameras(ws, g);
  const size_t num_sfm = cameras.size();
  for (GeolocatedCamera& c : LocatedCameras(ws / "locate" / "locate.json", &g))
    cameras.push_back(std::move(c));
  WriteCamerasCsv((out / "cameras.csv").string(), cameras);
  WriteCamerasGeoJson((out / "cameras.geojson").string(), cameras);

  std::string source;
  const NadirView nadir = ReadNadirViewJson((ws / "nadir.json").string(), nullptr, &source);
  CheckNadirImageMatches((ws / "nadir.json").string(), (ws / "nadir.png").string());
  WriteFootprintGeoJson((out / "footprint.geojson").string(), RenderFootprint(nadir, g),
                        {{"source", source}, {"epsg", g.epsg}});
  cv::Mat bgra = cv::imread((ws / "nadir.png").string(), cv::IMREAD_UNCHANGED);
  if (bgra.empty() || bgra.channels() != 4) {
    throw BadInput((ws / "nadir.png").string(), "not an RGBA PNG");
  }
  cv::Mat rgba_mat;
  cv::cvtColor(bgra, rgba_mat, cv::COLOR_BGRA2RGBA);
  ImageU8 rgba(rgba_mat.cols, rgba_mat.rows, 4);
  std::memcpy(rgba.data.data(), rgba_mat.data, rgba.data.size());
  GeoTiffWriteOptions tiff;
  tiff.num_threads = o.num_threads;
  WriteOrthoTif((out / "ortho.tif").string(), rgba, nadir, g, tiff);

  PointCloud points = lw.points;
  TransformPointCloud(model_from_leveled, &points, Eigen::Vector3d::Zero());
  WriteModelGeoPly((out / "model_geo.ply").string(), points, g);
  Json f;
  f["cameras"] = static_cast<int>(cameras.size());
  f["cameras_from_sfm"] = static_cast<int>(num_sfm);
  f["cameras_from_photo"] = static_cast<int>(cameras.size() - num_sfm);
  f["points"] = static_cast<int64_t>(points.size());
  // The splats the render used, georeferenced.
  const std::string splats = SplatsForWorkspace(o.splats, ws);
  if (source == "splats" && !splats.empty()) {
    const GaussianSplats geo = SplatsInCrs(ReadSplatsPly(splats), g);
    WriteSplatsGeoPly((out / "splats_geo.ply").string(), geo, g);
    WriteSplatsGlb((out / "splats.glb").string(), geo, g);
    f["splats"] = static_cast<int64_t>(geo.size());
    f["splats_sh_degree"] = geo.sh_degree;
  }
  ReportProgress(progress, "export", 1, 1);
  return f;
}

}  // namespace geoalign
