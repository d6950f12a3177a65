#include "synth/survey.h"

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <random>

#include "core/error.h"
#include "core/file_util.h"
#include "core/log.h"
#include "georef/dem.h"
#include "georef/geodesy.h"
#include "georef/raster.h"
#include "reconstruct/exif_write.h"
#include "synth/noise.h"
#include "synth/photo.h"

namespace geoalign {
namespace fs = std::filesystem;

namespace {

double Seconds(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// Resamples `raster` onto the world's north-up grid (world = UTM - origin).
DrapedTexture DrapeRaster(const GeoRaster& raster, const UtmZone& zone, const Eigen::Vector2d& origin_en,
                          double half_extent, double texel) {
  DrapedTexture tex;
  const int n = static_cast<int>(std::ceil(2 * half_extent / texel));
  tex.texel_m = texel;
  tex.origin_x = -half_extent + texel / 2;
  tex.origin_y = half_extent - texel / 2;
  // Raster pixel of each texel: exact on a coarse lattice, bilinear in between
  // (the mapping is smooth at this scale).
  const int step = 16, m = n / step + 2;
  std::vector<Eigen::Vector2d> lattice(static_cast<size_t>(m) * m);
  Eigen::Vector2d lo(1e18, 1e18), hi(-1e18, -1e18);
  for (int j = 0; j < m; ++j) {
    for (int i = 0; i < m; ++i) {
      const Eigen::Vector2d en = origin_en + Eigen::Vector2d(tex.origin_x + i * step * texel,
                                                             tex.origin_y - j * step * texel);
      const Eigen::Vector2d ll = Wgs84FromUtm(en, zone);
      const Eigen::Vector2d px = raster.PixelFromCrs(raster.CrsFromWgs84(LatLon{ll.x(), ll.y()}));
      lattice[static_cast<size_t>(j) * m + i] = px;
      lo = lo.cwiseMin(px);
      hi = hi.cwiseMax(px);
    }
  }
  const int x0 = std::max(0, static_cast<int>(std::floor(lo.x())) - 1);
  const int y0 = std::max(0, static_cast<int>(std::floor(lo.y())) - 1);
  const int x1 = std::min(raster.Width(), static_cast<int>(std::ceil(hi.x())) + 2);
  const int y1 = std::min(raster.Height(), static_cast<int>(std::ceil(hi.y())) + 2);
  if (x1 - x0 < 2 || y1 - y0 < 2) throw BadInput(raster.path(), "the raster does not cover the site");
  const RasterWindow window = raster.Read(x0, y0, x1 - x0, y1 - y0, x1 - x0, y1 - y0);
  const ImageU8& src = window.image;
  tex.image = ImageU8(n, n, 3, 0);
  for (int y = 0; y < n; ++y) {
    for (int x = 0; x < n; ++x) {
      const double fi = static_cast<double>(x) / step, fj = static_cast<double>(y) / step;
      const int i0 = static_cast<int>(fi), j0 = static_cast<int>(fj);
      const double ai = fi - i0, aj = fj - j0;
      const auto& l = lattice;
      const Eigen::Vector2d px =
          (1 - aj) * ((1 - ai) * l[j0 * m + i0] + ai * l[j0 * m + i0 + 1]) +
          aj * ((1 - ai) * l[(j0 + 1) * m + i0] + ai * l[(j0 + 1) * m + i0 + 1]);
      const double sx = px.x() - x0, sy = px.y() - y0;
      if (sx < 0 || sy < 0 || sx > src.width - 1.001 || sy > src.height - 1.001) continue;
      const int ix = static_cast<int>(sx), iy = static_cast<int>(sy);
      const double ax = sx - ix, ay = sy - iy;
      for (int c = 0; c < 3; ++c) {
        const int cc = std::min(c, src.channels - 1);
        const double v = (1 - ay) * ((1 - ax) * src.Pixel(ix, iy)[cc] + ax * src.Pixel(ix + 1, iy)[cc]) +
                         ay * ((1 - ax) * src.Pixel(ix, iy + 1)[cc] + ax * src.Pixel(ix + 1, iy + 1)[cc]);
        tex.image.Pixel(x, y)[c] = static_cast<uint8_t>(std::lround(v));
      }
    }
  }
  return tex;
}

// Least-squares plane z = a x + b y + c of the terrain over [-h, h]^2 around `center`.
Eigen::Vector4d FitGroundPlane(const SynthWorld& world, const Eigen::Vector2d& center, double h) {
  Eigen::Matrix3d ata = Eigen::Matrix3d::Zero();
  Eigen::Vector3d atb = Eigen::Vector3d::Zero();
  const int n = 40;
  for (int j = 0; j <= n; ++j) {
    for (int i = 0; i <= n; ++i) {
      const double x = center.x() - h + 2 * h * i / n, y = center.y() - h + 2 * h * j / n;
      const Eigen::Vector3d a(x, y, 1);
      ata += a * a.transpose();
      atb += a * world.TerrainHeight(x, y);
    }
  }
  const Eigen::Vector3d abc = ata.ldlt().solve(atb);
  Eigen::Vector3d normal(-abc.x(), -abc.y(), 1.0);
  const double len = normal.norm();
  return Eigen::Vector4d(normal.x() / len, normal.y() / len, normal.z() / len, -abc.z() / len);
}

}  // namespace

bool SynthSurveyOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& m) {
    if (error) *error = m;
    return false;
  };
  if (out_dir.empty()) return fail("--out is required");
  if (!(std::abs(lat_deg) <= 84 && std::abs(lon_deg) <= 180)) return fail("--lat must be within +-84 (UTM) and --lon within +-180");
  if (!camera.IsValid(error) || !flight.IsValid(error)) return false;
  if (gps != "noisy" && gps != "none") return fail("--gps must be 'noisy' or 'none'");
  if (gps_noise_m < 0 || gps_vertical_noise_m < 0) return fail("GPS noise must be >= 0");
  if (!(satellite_gsd_m >= 0.05 && satellite_gsd_m <= 100)) return fail("--satellite-gsd must be in 0.05..100 m");
  if (!(satellite_extent_factor >= 1 && satellite_extent_factor <= 20)) return fail("satellite extent factor must be in 1..20");
  if (satellite_buildings_removed < 0 || satellite_buildings_added < 0) return fail("building changes must be >= 0");
  if (jpeg_quality < 10 || jpeg_quality > 100) return fail("--jpeg-quality must be in 10..100");
  if (photo_samples_per_axis < 1 || photo_samples_per_axis > 8) return fail("photo samples must be in 1..8");
  if (relief_m < 0 || building_density < 0 || tree_density < 0 || num_ponds < 0) return fail("world parameters must be >= 0");
  return true;
}

void ApplySynthOptionsJson(const Json& j, SynthSurveyOptions* o) {
  for (auto it = j.begin(); it != j.end(); ++it) {
    const std::string& k = it.key();
    const Json& v = it.value();
    try {
      if (k == "comment") continue;
      else if (k == "seed") o->seed = v.get<uint64_t>();
      else if (k == "lat") o->lat_deg = v.get<double>();
      else if (k == "lon") o->lon_deg = v.get<double>();
      else if (k == "origin_height_m") o->origin_height_m = v.get<double>();
      else if (k == "flight") o->flight.pattern = FlightPatternFromName(v.get<std::string>());
      else if (k == "num_images") o->flight.num_images = v.get<int>();
      else if (k == "altitude_m") o->flight.altitude_m = v.get<double>();
      else if (k == "altitude_end_m") o->flight.altitude_end_m = v.get<double>();
      else if (k == "front_overlap") o->flight.front_overlap = v.get<double>();
      else if (k == "side_overlap") o->flight.side_overlap = v.get<double>();
      else if (k == "heading_deg") o->flight.heading_deg = v.get<double>();
      else if (k == "tilt_deg") o->flight.tilt_deg = v.get<double>();
      else if (k == "radius_m") o->flight.radius_m = v.get<double>();
      else if (k == "spiral_turns") o->flight.spiral_turns = v.get<double>();
      else if (k == "attitude_noise_deg") o->flight.attitude_noise_deg = v.get<double>();
      else if (k == "width") o->camera.width = v.get<int>();
      else if (k == "height") o->camera.height = v.get<int>();
      else if (k == "focal_px") o->camera.focal_px = v.get<double>();
      else if (k == "k1") o->camera.k1 = v.get<double>();
      else if (k == "k2") o->camera.k2 = v.get<double>();
      else if (k == "sensor_width_mm") o->camera.sensor_width_mm = v.get<double>();
      else if (k == "make") o->make = v.get<std::string>();
      else if (k == "model") o->model = v.get<std::string>();
      else if (k == "gps") o->gps = v.get<std::string>();
      else if (k == "gps_noise_m") o->gps_noise_m = v.get<double>();
      else if (k == "gps_vertical_noise_m") o->gps_vertical_noise_m = v.get<double>();
      else if (k == "satellite_gsd_m") o->satellite_gsd_m = v.get<double>();
      else if (k == "satellite_extent_factor") o->satellite_extent_factor = v.get<double>();
      else if (k == "satellite_buildings_removed") o->satellite_buildings_removed = v.get<int>();
      else if (k == "satellite_buildings_added") o->satellite_buildings_added = v.get<int>();
      else if (k == "satellite_off_nadir_deg") o->satellite_off_nadir_deg = v.get<double>();
      else if (k == "satellite_jpeg_quality") o->satellite_jpeg_quality = v.get<int>();
      else if (k == "relief_m") o->relief_m = v.get<double>();
      else if (k == "building_density") o->building_density = v.get<double>();
      else if (k == "tree_density") o->tree_density = v.get<double>();
      else if (k == "num_ponds") o->num_ponds = v.get<int>();
      else if (k == "texture") o->texture_path = v.get<std::string>();
      else if (k == "photo_samples_per_axis") o->photo_samples_per_axis = v.get<int>();
      else if (k == "jpeg_quality") o->jpeg_quality = v.get<int>();
      else if (k == "photo_noise_sigma") o->photo_noise_sigma = v.get<double>();
      else throw std::invalid_argument("unknown field '" + k + "'");
    } catch (const nlohmann::json::exception& e) {
      throw std::invalid_argument("field '" + k + "': " + e.what());
    }
  }
}

Json SynthOptionsToJson(const SynthSurveyOptions& o) {
  Json j;
  j["seed"] = o.seed;
  j["lat"] = o.lat_deg;
  j["lon"] = o.lon_deg;
  j["origin_height_m"] = o.origin_height_m;
  j["flight"] = FlightPatternName(o.flight.pattern);
  j["num_images"] = o.flight.num_images;
  j["altitude_m"] = o.flight.altitude_m;
  j["altitude_end_m"] = o.flight.altitude_end_m;
  j["front_overlap"] = o.flight.front_overlap;
  j["side_overlap"] = o.flight.side_overlap;
  j["heading_deg"] = o.flight.heading_deg;
  j["tilt_deg"] = o.flight.tilt_deg;
  j["radius_m"] = o.flight.radius_m;
  j["spiral_turns"] = o.flight.spiral_turns;
  j["attitude_noise_deg"] = o.flight.attitude_noise_deg;
  j["width"] = o.camera.width;
  j["height"] = o.camera.height;
  j["focal_px"] = o.camera.focal_px;
  j["k1"] = o.camera.k1;
  j["k2"] = o.camera.k2;
  j["sensor_width_mm"] = o.camera.sensor_width_mm;
  j["make"] = o.make;
  j["model"] = o.model;
  j["gps"] = o.gps;
  j["gps_noise_m"] = o.gps_noise_m;
  j["gps_vertical_noise_m"] = o.gps_vertical_noise_m;
  j["satellite_gsd_m"] = o.satellite_gsd_m;
  j["satellite_extent_factor"] = o.satellite_extent_factor;
  j["satellite_buildings_removed"] = o.satellite_buildings_removed;
  j["satellite_buildings_added"] = o.satellite_buildings_added;
  j["satellite_off_nadir_deg"] = o.satellite_off_nadir_deg;
  j["satellite_jpeg_quality"] = o.satellite_jpeg_quality;
  j["relief_m"] = o.relief_m;
  j["building_density"] = o.building_density;
  j["tree_density"] = o.tree_density;
  j["num_ponds"] = o.num_ponds;
  j["texture"] = o.texture_path;
  j["photo_samples_per_axis"] = o.photo_samples_per_axis;
  j["jpeg_quality"] = o.jpeg_quality;
  j["photo_noise_sigma"] = o.photo_noise_sigma;
  return j;
}

std::string FindSynthPreset(const std::string& name_or_path) {
  if (name_or_path.size() > 5 && name_or_path.substr(name_or_path.size() - 5) == ".json") {
    if (!fs::exists(name_or_path)) throw BadInput(name_or_path, "no such preset file");
    return name_or_path;
  }
  std::vector<fs::path> dirs;
  if (const char* env = std::getenv("GEOALIGN_SAMPLES_DIR")) dirs.emplace_back(env);
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    for (fs::path d = exe.parent_path(); !d.empty() && d != d.root_path(); d = d.parent_path()) {
      dirs.push_back(d / "samples");
      if (dirs.size() > 6) break;
    }
  }
  dirs.emplace_back("samples");
  for (const fs::path& d : dirs) {
    const fs::path p = d / (name_or_path + ".json");
    if (fs::exists(p, ec)) return p.string();
  }
  throw BadInput("samples/" + name_or_path + ".json",
                 "no such preset (looked beside the executable, in ./samples and $GEOALIGN_SAMPLES_DIR)");
}

SynthSurveyReport GenerateSynthSurvey(const SynthSurveyOptions& options_in, const ProgressCallback& progress) {
  const auto t_start = std::chrono::steady_clock::now();
  SynthSurveyOptions options = options_in;
  std::string error;
  if (!options.IsValid(&error)) throw UsageError(error);
  const fs::path out(options.out_dir);
  std::error_code ec;
  fs::create_directories(out / "images", ec);
  if (ec) throw BadInput(out.string(), "cannot create the output folder: " + ec.message());

  // A draped raster puts the site inside it (its centre unless the origin already lies within).
  std::unique_ptr<GeoRaster> texture_raster;
  if (!options.texture_path.empty()) {
    texture_raster = GeoRaster::Open(options.texture_path);
    const Eigen::Vector2d px = texture_raster->PixelFromCrs(
        texture_raster->CrsFromWgs84(LatLon{options.lat_deg, options.lon_deg}));
    const double margin = 0.25;
    if (!(px.x() > margin * texture_raster->Width() && px.x() < (1 - margin) * texture_raster->Width() &&
          px.y() > margin * texture_raster->Height() && px.y() < (1 - margin) * texture_raster->Height())) {
      const LatLon c = texture_raster->Wgs84FromPixel(
          Eigen::Vector2d(texture_raster->Width() / 2.0 - 0.5, texture_raster->Height() / 2.0 - 0.5));
      options.lat_deg = c.lat;
      options.lon_deg = c.lon;
      LogInfo("synth: site moved to the texture's centre " + std::to_string(c.lat) + ", " + std::to_string(c.lon));
    }
  }
  const UtmZone zone = UtmZoneFor(options.lat_deg, options.lon_deg);
  const Eigen::Vector2d origin_en = UtmFromWgs84(options.lat_deg, options.lon_deg, zone);

  // Flight first (over flat ground at z = 0): its extent sizes the world and the satellite image.
  ReportProgress(progress, "world", 0, 1, "planning the flight and the world");
  const std::vector<FlightPose> poses = PlanFlight(options.flight, options.camera, options.seed);
  const double flight_half = FlightHalfExtent(poses, options.camera, options.flight.center);
  const double gsd = options.satellite_gsd_m;
  const double sat_half = std::ceil(std::max(flight_half * options.satellite_extent_factor, 100.0) / gsd) * gsd;
  SynthWorldOptions world_options;
  world_options.half_extent_m = std::max(std::abs(options.flight.center.x()), std::abs(options.flight.center.y())) + sat_half + 40;
  world_options.terrain_spacing_m = std::max(2.0, 2 * world_options.half_extent_m / 3000);
  world_options.relief_m = options.relief_m;
  world_options.building_density = options.building_density;
  world_options.tree_density = options.tree_density;
  world_options.num_ponds = options.num_ponds;
  world_options.buildings_and_trees = options.texture_path.empty();
  if (!world_options.IsValid(&error)) throw UsageError("the flight is too large for a synthetic world: " + error);
  const auto t_world = std::chrono::steady_clock::now();
  SynthWorld world = SynthWorld::Generate(world_options, options.seed);
  if (texture_raster) {
    const double texel = std::clamp(texture_raster->GroundGsdAt(Eigen::Vector2d(
                                        texture_raster->Width() / 2.0, texture_raster->Height() / 2.0)),
                                    0.1, 2.0);
    world.SetTexture(DrapeRaster(*texture_raster, zone, origin_en, world_options.half_extent_m, texel));
  }
  std::vector<int> removed;
  const std::vector<SynthBuilding> sat_buildings = world.ChangedBuildings(
      options.satellite_buildings_removed, options.satellite_buildings_added, options.seed ^ 0xBADC0DEull, &removed);
  const std::unique_ptr<RayCaster> caster = world.BuildCaster();
  const std::unique_ptr<RayCaster> sat_caster = world.BuildCaster(&sat_buildings);
  SynthSurveyReport report;
  report.time_world_s = Seconds(t_world);
  ReportProgress(progress, "world", 1, 1, std::to_string(world.buildings().size()) + " buildings, " +
                                             std::to_string(world.trees().size()) + " trees");

  // Photos.
  const auto t_photos = std::chrono::steady_clock::now();
  const Camera camera = options.camera.ToCamera();
  const SynthAppearance look = SurveyDayLook(options.seed);
  PhotoRenderOptions photo_options;
  photo_options.samples_per_axis = options.photo_samples_per_axis;
  photo_options.noise_sigma = options.photo_noise_sigma;
  photo_options.num_threads = options.num_threads;
  std::mt19937_64 gps_rng(HashU64(options.seed ^ 0x6A5ull));
  std::normal_distribution<double> gauss(0.0, 1.0);
  Json images = Json::array();
  for (size_t k = 0; k < poses.size(); ++k) {
    const FlightPose& pose = poses[k];
    char name[32];
    std::snprintf(name, sizeof(name), "img_%04zu.jpg", k + 1);
    const fs::path path = out / "images" / name;
    const ImageU8 photo = RenderSynthPhoto(world, *caster, camera, pose.cam_from_world, look, photo_options,
                                           HashCombine(options.seed, k));
    const Eigen::Vector2d en = origin_en + pose.center.head<2>();
    const Eigen::Vector2d ll = Wgs84FromUtm(en, zone);
    const double h = options.origin_height_m + pose.center.z();
    double convergence = 0, scale = 1;
    UtmConvergenceAndScale(ll.x(), ll.y(), zone, &convergence, &scale);
    ExifWriteData exif;
    exif.make = options.make;
    exif.model = options.model;
    exif.focal_length_mm = options.camera.FocalLengthMm();
    exif.focal_length_35mm = static_cast<int>(std::lround(options.camera.FocalLength35mm()));
    exif.focal_plane_px_per_mm = options.camera.width / options.camera.sensor_width_mm;
    exif.width = camera.width;
    exif.height = camera.height;
    char datetime[32];
    std::snprintf(datetime, sizeof(datetime), "2026:06:21 10:%02d:%02d", static_cast<int>(k * 2 / 60) % 60,
                  static_cast<int>(k * 2) % 60);
    exif.datetime_original = datetime;
    Json exif_gps = nullptr;
    if (options.gps == "noisy") {
      const Eigen::Vector2d en_noisy = en + options.gps_noise_m * Eigen::Vector2d(gauss(gps_rng), gauss(gps_rng));
      const Eigen::Vector2d ll_noisy = Wgs84FromUtm(en_noisy, zone);
      const double h_noisy = h + options.gps_vertical_noise_m * gauss(gps_rng);
      exif.gps = ExifGps{ll_noisy.x(), ll_noisy.y(), h_noisy};
      exif_gps = Json{{"lat", ll_noisy.x()}, {"lon", ll_noisy.y()}, {"alt_m", h_noisy},
                      {"error_m", {en_noisy.x() - en.x(), en_noisy.y() - en.y(), h_noisy - h}}};
    }
    {
      AtomicOutput atomic(path);
      WriteImageFile(atomic.temp_path().string(), photo, options.jpeg_quality);
      WriteExif(atomic.temp_path().string(), exif);
      atomic.Commit();
    }
    report.image_paths.push_back(path.string());
    Json im;
    im["name"] = name;
    im["cam_from_world"] = JsonFromMatrix(pose.cam_from_world.ToMatrix3x4());
    im["center_world"] = {pose.center.x(), pose.center.y(), pose.center.z()};
    im["center_crs"] = {en.x(), en.y(), h};
    im["lat"] = ll.x();
    im["lon"] = ll.y();
    im["height_m"] = h;
    im["height_above_ground_m"] = pose.center.z() - world.TerrainHeight(pose.center.x(), pose.center.y());
    im["yaw_deg"] = WrapDegrees360(pose.grid_yaw_deg + convergence);
    im["grid_yaw_deg"] = pose.grid_yaw_deg;
    im["tilt_deg"] = pose.tilt_deg;
    im["exif_gps"] = exif_gps;
    images.push_back(im);
    ReportProgress(progress, "photos", static_cast<int64_t>(k + 1), static_cast<int64_t>(poses.size()), name);
  }
  report.time_photos_s = Seconds(t_photos);

  // Satellite image of another day, in the site's UTM CRS.
  const auto t_sat = std::chrono::steady_clock::now();
  ReportProgress(progress, "satellite", 0, 1, "rendering");
  SatelliteRenderOptions sat;
  sat.view.center = options.flight.center;
  sat.view.gsd = gsd;
  sat.view.width = sat.view.height = static_cast<int>(std::lround(2 * sat_half / gsd));
  sat.off_nadir_deg = options.satellite_off_nadir_deg;
  sat.look = SatelliteDayLook(options.seed);
  sat.jpeg_quality = options.satellite_jpeg_quality;
  sat.num_threads = options.num_threads;
  const ImageU8 sat_image = RenderSynthSatellite(world, *sat_caster, sat_buildings, sat);
  const GeoTransform gt = {origin_en.x() + sat.view.center.x() - sat.view.width * gsd / 2, gsd, 0.0,
                           origin_en.y() + sat.view.center.y() + sat.view.height * gsd / 2, 0.0, -gsd};
  const fs::path sat_path = out / "satellite.tif";
  WriteGeoTiff(sat_path.string(), sat_image, gt, "EPSG:" + std::to_string(zone.Epsg()));
  report.time_satellite_s = Seconds(t_sat);
  ReportProgress(progress, "satellite", 1, 1, sat_path.string());

  // The bare terrain as a DEM (ellipsoidal heights, the world's CRS) at the
  // terrain grid's spacing: the vertical reference a user would bring (`--dem`).
  const double dem_spacing = world_options.terrain_spacing_m;
  const int dem_n = static_cast<int>(std::floor(2 * world_options.half_extent_m / dem_spacing));
  std::vector<float> dem_heights(static_cast<size_t>(dem_n) * dem_n);
  const double dem_x0 = -0.5 * dem_n * dem_spacing, dem_y1 = 0.5 * dem_n * dem_spacing;
  for (int r = 0; r < dem_n; ++r) {
    for (int c = 0; c < dem_n; ++c) {
      dem_heights[static_cast<size_t>(r) * dem_n + c] = static_cast<float>(
          options.origin_height_m +
          world.TerrainHeight(dem_x0 + (c + 0.5) * dem_spacing, dem_y1 - (r + 0.5) * dem_spacing));
    }
  }
  const GeoTransform dem_gt = {origin_en.x() + dem_x0, dem_spacing, 0.0, origin_en.y() + dem_y1, 0.0, -dem_spacing};
  WriteDemGeoTiff((out / "dem.tif").string(), dem_heights, dem_n, dem_n, dem_gt,
                  "EPSG:" + std::to_string(zone.Epsg()));

  // Truth.
  const Eigen::Vector4d plane = FitGroundPlane(world, options.flight.center, flight_half);
  Json truth;
  truth["generator"] = "geoalign synth";
  truth["seed"] = options.seed;
  truth["crs"] = {{"epsg", zone.Epsg()}, {"utm_zone", zone.zone}, {"north", zone.north}};
  truth["origin"] = {{"lat", options.lat_deg}, {"lon", options.lon_deg}, {"height_m", options.origin_height_m},
                     {"easting", origin_en.x()}, {"northing", origin_en.y()}};
  truth["world_frame"] =
      "x = easting - origin.easting, y = northing - origin.northing (UTM grid metres), "
      "z = ellipsoidal height - origin.height_m";
  truth["vertical_datum"] = {{"heights", "WGS84 ellipsoidal metres"},
                             {"ground_height_at_origin_m", options.origin_height_m + world.TerrainHeight(0, 0)},
                             {"exif_gps_altitude", "ellipsoidal"}};
  truth["dem"] = {{"path", "dem.tif"}, {"heights", "WGS84 ellipsoidal metres of the bare terrain"},
                  {"spacing_m", dem_spacing}, {"epsg", zone.Epsg()}};
  truth["ground_plane_world"] = {plane[0], plane[1], plane[2], plane[3]};
  truth["camera"] = {{"model", CameraModelName(camera.model)}, {"width", camera.width}, {"height", camera.height},
                     {"params", camera.params}, {"pixel_convention", "colmap (top-left pixel centre at 0.5, 0.5)"},
                     {"focal_length_mm", options.camera.FocalLengthMm()},
                     {"focal_length_35mm", options.camera.FocalLength35mm()},
                     {"sensor_width_mm", options.camera.sensor_width_mm}};
  truth["flight"] = {{"pattern", FlightPatternName(options.flight.pattern)}, {"num_images", static_cast<int>(poses.size())},
                     {"altitude_m", options.flight.altitude_m}, {"half_extent_m", flight_half},
                     {"center_world", {options.flight.center.x(), options.flight.center.y()}}};
  truth["gps"] = {{"mode", options.gps}, {"noise_m", options.gps_noise_m}, {"vertical_noise_m", options.gps_vertical_noise_m}};
  truth["images"] = images;
  truth["satellite"] = {{"path", "satellite.tif"}, {"epsg", zone.Epsg()}, {"width", sat.view.width},
                        {"height", sat.view.height}, {"gsd_m", gsd},
                        {"geo_transform", {gt[0], gt[1], gt[2], gt[3], gt[4], gt[5]}},
                        {"off_nadir_deg", sat.off_nadir_deg}, {"buildings_removed", removed},
                        {"buildings_added", static_cast<int>(sat_buildings.size() + removed.size()) -
                                                static_cast<int>(world.buildings().size())}};
  truth["world"] = {{"half_extent_m", world_options.half_extent_m}, {"num_buildings", world.buildings().size()},
                    {"num_trees", world.trees().size()}, {"num_ponds", world.ponds().size()},
                    {"texture", options.texture_path}};
  const fs::path truth_path = out / "truth.json";
  WriteJsonFileAtomic(truth_path, truth);
  WriteJsonFileAtomic(out / "synth_options.json", SynthOptionsToJson(options));

  report.out_dir = out.string();
  report.num_images = static_cast<int>(poses.size());
  report.satellite_path = sat_path.string();
  report.truth_path = truth_path.string();
  report.epsg = zone.Epsg();
  report.flight_half_extent_m = flight_half;
  report.satellite_gsd_m = gsd;
  report.satellite_width = sat.view.width;
  report.satellite_height = sat.view.height;
  report.time_total_s = Seconds(t_start);
  return report;
}

}  // namespace geoalign
