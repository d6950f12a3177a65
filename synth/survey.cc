#include "synth/survey.h"

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <random>

#include "core/error.h"
#include "core/file_util.h"
#include "core/gimbal.h"
#include "core/log.h"
#include "core/ply_io.h"
#include "core/timer.h"
#include "georef/dem.h"
#include "georef/geodesy.h"
#include "georef/raster.h"
#include "reconstruct/exif_write.h"
#include "synth/drape.h"
#include "synth/noise.h"
#include "synth/photo.h"
#include "synth/splats.h"

namespace geoalign {
namespace fs = std::filesystem;

namespace {

// The truth ground plane under the flight (truth.json's ground_plane_world):
// the least-squares plane z = a x + b y + c through the terrain sampled on a
// 41 x 41 lattice over [-h, h]^2 around `center`, as [nx, ny, nz, d] with
// n.p + d = 0, |n| = 1, nz > 0. Not a RANSAC fit (reconstruct/ground_plane.h).
Eigen::Vector4d TruthGroundPlaneUnderFlight(const SynthWorld& world, const Eigen::Vector2d& center,
                                            double h) {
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

// The site: the world's origin in the UTM zone it lies in.
struct Site {
  UtmZone zone;
  Eigen::Vector2d origin_en;  // UTM easting, northing of the world origin
};

// Opens the texture to drape, if any; a draped raster puts the site inside
// it (its centre unless the origin already lies within).
std::unique_ptr<GeoRaster> OpenTextureAndPlaceSite(SynthSurveyOptions* options) {
  std::unique_ptr<GeoRaster> texture_raster;
  if (options->texture_path.empty()) return texture_raster;
  texture_raster = GeoRaster::Open(options->texture_path);
  const Eigen::Vector2d px = texture_raster->PixelFromCrs(
      texture_raster->CrsFromWgs84(LatLon{options->lat_deg, options->lon_deg}));
  const double margin = 0.25;
  if (!(px.x() > margin * texture_raster->Width() &&
        px.x() < (1 - margin) * texture_raster->Width() &&
        px.y() > margin * texture_raster->Height() &&
        px.y() < (1 - margin) * texture_raster->Height())) {
    const LatLon c = texture_raster->Wgs84FromPixel(
        Eigen::Vector2d(texture_raster->Width() / 2.0 - 0.5, texture_raster->Height() / 2.0 - 0.5));
    options->lat_deg = c.lat;
    options->lon_deg = c.lon;
    LogInfo("synth: site moved to the texture's centre " + std::to_string(c.lat) + ", " +
            std::to_string(c.lon));
  }
  return texture_raster;
}

// The flight (over flat ground at z = 0) and the sizes it implies: its extent
// sizes the world and the satellite image.
struct SurveyPlan {
  std::vector<FlightPose> poses;
  double flight_half = 0;  // m
  double gsd = 0;          // satellite, m
  double sat_half = 0;     // satellite half side, m
  SynthWorldOptions world_options;
};

SurveyPlan PlanSurvey(const SynthSurveyOptions& options) {
  SurveyPlan plan;
  plan.poses = PlanFlight(options.flight, options.camera, options.seed);
  plan.flight_half = FlightHalfExtent(plan.poses, options.camera, options.flight.center);
  const double flight_half = plan.flight_half;
  const double gsd = plan.gsd = options.satellite_gsd_m;
  const double sat_half = plan.sat_half =
      std::ceil(std::max(flight_half * options.satellite_extent_factor, 100.0) / gsd) * gsd;
  SynthWorldOptions& world_options = plan.world_options;
  world_options.half_extent_m =
      std::max(std::abs(options.flight.center.x()), std::abs(options.flight.center.y())) +
      sat_half + 40;
  world_options.terrain_spacing_m = std::max(2.0, 2 * world_options.half_extent_m / 3000);
  world_options.relief_m = options.relief_m;
  world_options.slope_percent = options.slope_percent;
  world_options.slope_azimuth_deg = options.slope_azimuth_deg;
  world_options.building_density = options.building_density;
  world_options.tree_density = options.tree_density;
  world_options.num_ponds = options.num_ponds;
  world_options.buildings_and_trees = options.texture_path.empty();
  std::string error;
  if (!world_options.IsValid(&error))
    throw UsageError("the flight is too large for a synthetic world: " + error);
  return plan;
}

// The world (with the draped texture), the satellite day's buildings and
// the two days' ray casters.
struct SurveyWorld {
  SynthWorld world;
  std::vector<int> removed;  // indices of the buildings the satellite day lacks
  std::vector<SynthBuilding> sat_buildings;
  std::unique_ptr<RayCaster> caster, sat_caster;
};

SurveyWorld BuildSurveyWorld(const SynthSurveyOptions& options,
                             const SynthWorldOptions& world_options,
                             const GeoRaster* texture_raster, const Site& site) {
  SurveyWorld sw{SynthWorld::Generate(world_options, options.seed), {}, {}, nullptr, nullptr};
  if (texture_raster) {
    const double texel =
        std::clamp(texture_raster->GroundGsdAt(Eigen::Vector2d(texture_raster->Width() / 2.0,
                                                               texture_raster->Height() / 2.0)),
                   0.1, 2.0);
    sw.world.SetTexture(DrapeRaster(*texture_raster, site.zone, site.origin_en,
                                    world_options.half_extent_m, texel));
  }
  sw.sat_buildings = sw.world.ChangedBuildings(options.satellite_buildings_removed,
                                               options.satellite_buildings_added,
                                               options.seed ^ 0xBADC0DEull, &sw.removed);
  sw.caster = sw.world.BuildCaster();
  sw.sat_caster = sw.world.BuildCaster(&sw.sat_buildings);
  return sw;
}

// EXIF of photo k (0-based) without GPS: camera, size, capture time (one
// photo every 2 s from 10:00).
ExifWriteData PhotoExif(const SynthSurveyOptions& options, const Camera& camera, size_t k) {
  ExifWriteData exif;
  exif.make = options.make;
  exif.model = options.model;
  exif.focal_length_mm = options.camera.FocalLengthMm();
  exif.focal_length_35mm = static_cast<int>(std::lround(options.camera.FocalLength35mm()));
  exif.focal_plane_px_per_mm = options.camera.width / options.camera.sensor_width_mm;
  exif.width = camera.width;
  exif.height = camera.height;
  char datetime[32];
  std::snprintf(datetime, sizeof(datetime), "2026:06:21 10:%02d:%02d",
                static_cast<int>(k * 2 / 60) % 60, static_cast<int>(k * 2) % 60);
  exif.datetime_original = datetime;
  return exif;
}

// The GPS noise of the whole flight: one sequence, photo after photo.
// The altitude drift is a random walk of its own generator (a survey
// without drift keeps the noise it always had).
struct GpsNoise {
  GpsNoise(uint64_t seed, double drift_m, size_t num_photos)
      : rng(HashU64(seed ^ 0x6A5ull)),
        drift_rng(HashU64(seed ^ 0xD41Full)),
        drift_step_m(drift_m / std::sqrt(static_cast<double>(std::max<size_t>(1, num_photos)))) {}
  std::mt19937_64 rng, drift_rng;
  std::normal_distribution<double> gauss{0.0, 1.0};
  double drift_step_m = 0.0;
  double drift_m = 0.0;  // the walk so far
};

// The GPS of a photo's EXIF for its true centre (UTM `en`, ellipsoidal `h`):
// the centre plus the next Gaussian noise, or none. Sets exif->gps; returns
// truth.json's exif_gps (null when none).
Json AddExifGps(const SynthSurveyOptions& options, const Site& site, const Eigen::Vector2d& en,
                double h, GpsNoise* noise, ExifWriteData* exif) {
  if (options.gps != "noisy") return nullptr;
  std::mt19937_64& gps_rng = noise->rng;
  std::normal_distribution<double>& gauss = noise->gauss;
  const Eigen::Vector2d en_noisy =
      en + options.gps_noise_m * Eigen::Vector2d(gauss(gps_rng), gauss(gps_rng));
  const Eigen::Vector2d ll_noisy = Wgs84FromUtm(en_noisy, site.zone);
  if (noise->drift_step_m > 0) noise->drift_m += noise->drift_step_m * gauss(noise->drift_rng);
  const double h_noisy = h + noise->drift_m + options.gps_vertical_noise_m * gauss(gps_rng);
  exif->gps = ExifGps{ll_noisy.x(), ll_noisy.y(), h_noisy};
  return Json{{"lat", ll_noisy.x()},
              {"lon", ll_noisy.y()},
              {"alt_m", h_noisy},
              {"error_m", {en_noisy.x() - en.x(), en_noisy.y() - en.y(), h_noisy - h}}};
}

// DJI XMP of a photo from its true pose: the gimbal angles of its attitude in
// true-north ENU (core/gimbal.h, the convention reconstruct/'s gravity cue and
// locate/ read: near nadir a small roll and the heading as yaw, as a DJI
// gimbal reports them), plus the flight's bias and the photo's noise on pitch
// and roll; the relative altitude is the height above the take-off ground
// plus the barometer's drift (a random walk like the GPS's).
struct XmpNoise {
  XmpNoise(uint64_t seed, const SynthSurveyOptions& options, size_t num_photos)
      : rng(HashU64(seed ^ 0x3B1Dull)) {
    pitch_bias_deg = options.gimbal_bias_deg * gauss(rng);
    roll_bias_deg = options.gimbal_bias_deg * gauss(rng);
    drift_step_m =
        options.baro_drift_m / std::sqrt(static_cast<double>(std::max<size_t>(1, num_photos)));
  }
  std::mt19937_64 rng;
  std::normal_distribution<double> gauss{0.0, 1.0};
  double pitch_bias_deg = 0, roll_bias_deg = 0, drift_step_m = 0, drift_m = 0;
};

Json AddDjiXmp(const SynthSurveyOptions& options, const FlightPose& pose, double takeoff_z,
               double convergence_deg, XmpNoise* noise, ExifWriteData* exif) {
  if (options.xmp != "dji") return nullptr;
  // The world is grid ENU (x easting, y northing, z up); true north is the
  // grid's turned by the convergence (a true bearing = the grid one +
  // convergence_deg).
  const Eigen::Matrix3d enu_from_world =
      Eigen::AngleAxisd(-RadFromDeg(convergence_deg), Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const GimbalAngles truth = GimbalAnglesFromEnuFromCamera(
      enu_from_world * pose.cam_from_world.rotation.conjugate().toRotationMatrix());
  noise->drift_m += noise->drift_step_m * noise->gauss(noise->rng);
  DjiXmp x;
  x.gimbal_pitch_deg =
      truth.pitch_deg + noise->pitch_bias_deg + options.gimbal_noise_deg * noise->gauss(noise->rng);
  x.gimbal_roll_deg =
      truth.roll_deg + noise->roll_bias_deg + options.gimbal_noise_deg * noise->gauss(noise->rng);
  x.gimbal_yaw_deg = x.flight_yaw_deg = truth.yaw_deg;
  x.relative_altitude_m = pose.center.z() - takeoff_z + noise->drift_m;
  exif->dji = x;
  return Json{{"relative_altitude_m", x.relative_altitude_m},
              {"gimbal_pitch_deg", x.gimbal_pitch_deg},
              {"gimbal_roll_deg", x.gimbal_roll_deg},
              {"gimbal_yaw_deg", x.gimbal_yaw_deg}};
}

// Renders, writes (JPEG with EXIF, atomically) photo k and returns its
// truth.json entry.
Json WritePhoto(const SynthSurveyOptions& options, const SurveyWorld& sw, const Site& site,
                const Camera& camera, const SynthAppearance& look,
                const PhotoRenderOptions& photo_options, const FlightPose& pose, size_t k,
                const fs::path& path, GpsNoise* gps_noise, XmpNoise* xmp_noise) {
  const ImageU8 photo = RenderSynthPhoto(sw.world, *sw.caster, camera, pose.cam_from_world, look,
                                         photo_options, HashCombine(options.seed, k));
  const Eigen::Vector2d en = site.origin_en + pose.center.head<2>();
  const Eigen::Vector2d ll = Wgs84FromUtm(en, site.zone);
  const double h = options.origin_height_m + pose.center.z();
  double convergence = 0, scale = 1;
  UtmConvergenceAndScale(ll.x(), ll.y(), site.zone, &convergence, &scale);
  ExifWriteData exif = PhotoExif(options, camera, k);
  const Json exif_gps = AddExifGps(options, site, en, h, gps_noise, &exif);
  const double yaw_deg = WrapDegrees360(pose.grid_yaw_deg + convergence);
  const Json exif_dji = AddDjiXmp(
      options, pose, sw.world.TerrainHeight(options.flight.center.x(), options.flight.center.y()),
      convergence, xmp_noise, &exif);
  {
    AtomicOutput atomic(path);
    WriteImageFile(atomic.temp_path().string(), photo, options.jpeg_quality);
    WriteExif(atomic.temp_path().string(), exif);
    atomic.Commit();
  }
  Json im;
  im["name"] = path.filename().string();
  im["cam_from_world"] = JsonFromMatrix(pose.cam_from_world.ToMatrix3x4());
  im["center_world"] = {pose.center.x(), pose.center.y(), pose.center.z()};
  im["center_crs"] = {en.x(), en.y(), h};
  im["lat"] = ll.x();
  im["lon"] = ll.y();
  im["height_m"] = h;
  im["height_above_ground_m"] =
      pose.center.z() - sw.world.TerrainHeight(pose.center.x(), pose.center.y());
  im["yaw_deg"] = yaw_deg;
  im["grid_yaw_deg"] = pose.grid_yaw_deg;
  im["tilt_deg"] = pose.tilt_deg;
  im["exif_gps"] = exif_gps;
  im["exif_dji"] = exif_dji;
  return im;
}

// Every photo of the flight into OUT/images (paths appended to `paths`);
// returns truth.json's images.
Json WritePhotos(const SynthSurveyOptions& options, const std::vector<FlightPose>& poses,
                 const SurveyWorld& sw, const Site& site, const fs::path& out,
                 std::vector<std::string>* paths, const ProgressCallback& progress) {
  const Camera camera = options.camera.ToCamera();
  const SynthAppearance look = SurveyDayLook(options.seed);
  PhotoRenderOptions photo_options;
  photo_options.samples_per_axis = options.photo_samples_per_axis;
  photo_options.noise_sigma = options.photo_noise_sigma;
  photo_options.num_threads = options.num_threads;
  GpsNoise gps_noise(options.seed, options.gps_altitude_drift_m, poses.size());
  XmpNoise xmp_noise(options.seed, options, poses.size());
  Json images = Json::array();
  for (size_t k = 0; k < poses.size(); ++k) {
    char name[32];
    std::snprintf(name, sizeof(name), "img_%04zu.jpg", k + 1);
    const fs::path path = out / "images" / name;
    images.push_back(WritePhoto(options, sw, site, camera, look, photo_options, poses[k], k, path,
                                &gps_noise, &xmp_noise));
    paths->push_back(path.string());
    ReportProgress(progress, "photos", static_cast<int64_t>(k + 1),
                   static_cast<int64_t>(poses.size()), name);
  }
  return images;
}

// The satellite image of another day, in the site's UTM CRS.
struct SatelliteOutput {
  SatelliteRenderOptions sat;
  GeoTransform gt;
  fs::path path;
};

SatelliteOutput WriteSatellite(const SynthSurveyOptions& options, const SurveyPlan& plan,
                               const SurveyWorld& sw, const Site& site, const fs::path& out) {
  SatelliteOutput s;
  SatelliteRenderOptions& sat = s.sat;
  const double gsd = plan.gsd;
  sat.view.center = options.flight.center;
  sat.view.gsd = gsd;
  sat.view.width = sat.view.height = static_cast<int>(std::lround(2 * plan.sat_half / gsd));
  sat.off_nadir_deg = options.satellite_off_nadir_deg;
  sat.look = SatelliteDayLook(options.seed);
  sat.jpeg_quality = options.satellite_jpeg_quality;
  sat.num_threads = options.num_threads;
  const ImageU8 sat_image = RenderSynthSatellite(sw.world, *sw.sat_caster, sw.sat_buildings, sat);
  s.gt = {site.origin_en.x() + sat.view.center.x() - sat.view.width * gsd / 2,  gsd, 0.0,
          site.origin_en.y() + sat.view.center.y() + sat.view.height * gsd / 2, 0.0, -gsd};
  s.path = out / "satellite.tif";
  WriteGeoTiff(s.path.string(), sat_image, s.gt, "EPSG:" + std::to_string(site.zone.Epsg()));
  return s;
}

// OUT/dem.tif: the bare terrain as a DEM (ellipsoidal heights, the world's
// CRS) at the terrain grid's spacing: the vertical reference a user would
// bring (`--dem`).
void WriteTruthDem(const SynthSurveyOptions& options, const SynthWorldOptions& world_options,
                   const SynthWorld& world, const Site& site, const fs::path& out) {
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
  const GeoTransform dem_gt = {site.origin_en.x() + dem_x0, dem_spacing, 0.0,
                               site.origin_en.y() + dem_y1, 0.0,         -dem_spacing};
  WriteDemGeoTiff((out / "dem.tif").string(), dem_heights, dem_n, dem_n, dem_gt,
                  "EPSG:" + std::to_string(site.zone.Epsg()));
}

// truth.json's camera, satellite and world entries.
Json CameraTruth(const SynthSurveyOptions& options, const Camera& camera) {
  return {{"model", CameraModelName(camera.model)},
          {"width", camera.width},
          {"height", camera.height},
          {"params", camera.params},
          {"pixel_convention", "colmap (top-left pixel centre at 0.5, 0.5)"},
          {"focal_length_mm", options.camera.FocalLengthMm()},
          {"focal_length_35mm", options.camera.FocalLength35mm()},
          {"sensor_width_mm", options.camera.sensor_width_mm}};
}

Json SatelliteTruth(const SatelliteOutput& s, const SurveyWorld& sw, const Site& site, double gsd) {
  const SatelliteRenderOptions& sat = s.sat;
  const GeoTransform& gt = s.gt;
  return {{"path", "satellite.tif"},
          {"epsg", site.zone.Epsg()},
          {"width", sat.view.width},
          {"height", sat.view.height},
          {"gsd_m", gsd},
          {"geo_transform", {gt[0], gt[1], gt[2], gt[3], gt[4], gt[5]}},
          {"off_nadir_deg", sat.off_nadir_deg},
          {"buildings_removed", sw.removed},
          {"buildings_added", static_cast<int>(sw.sat_buildings.size() + sw.removed.size()) -
                                  static_cast<int>(sw.world.buildings().size())}};
}

// truth.json (synth/survey.h lists its fields).
Json TruthJson(const SynthSurveyOptions& options, const SurveyPlan& plan, const SurveyWorld& sw,
               const Site& site, const Json& images, const SatelliteOutput& sat) {
  const SynthWorld& world = sw.world;
  const UtmZone& zone = site.zone;
  const Eigen::Vector4d plane =
      TruthGroundPlaneUnderFlight(world, options.flight.center, plan.flight_half);
  Json truth;
  truth["generator"] = "geoalign synth";
  truth["seed"] = options.seed;
  truth["crs"] = {{"epsg", zone.Epsg()}, {"utm_zone", zone.zone}, {"north", zone.north}};
  truth["origin"] = {{"lat", options.lat_deg},
                     {"lon", options.lon_deg},
                     {"height_m", options.origin_height_m},
                     {"easting", site.origin_en.x()},
                     {"northing", site.origin_en.y()}};
  truth["world_frame"] =
      "x = easting - origin.easting, y = northing - origin.northing (UTM grid metres), "
      "z = ellipsoidal height - origin.height_m";
  truth["vertical_datum"] = {
      {"heights", "WGS84 ellipsoidal metres"},
      {"ground_height_at_origin_m", options.origin_height_m + world.TerrainHeight(0, 0)},
      {"exif_gps_altitude", "ellipsoidal"}};
  truth["dem"] = {{"path", "dem.tif"},
                  {"heights", "WGS84 ellipsoidal metres of the bare terrain"},
                  {"spacing_m", plan.world_options.terrain_spacing_m},
                  {"epsg", zone.Epsg()}};
  truth["ground_plane_world"] = {plane[0], plane[1], plane[2], plane[3]};
  truth["camera"] = CameraTruth(options, options.camera.ToCamera());
  truth["flight"] = {{"pattern", FlightPatternName(options.flight.pattern)},
                     {"num_images", static_cast<int>(plan.poses.size())},
                     {"altitude_m", options.flight.altitude_m},
                     {"half_extent_m", plan.flight_half},
                     {"center_world", {options.flight.center.x(), options.flight.center.y()}}};
  truth["gps"] = {{"mode", options.gps},
                  {"noise_m", options.gps_noise_m},
                  {"vertical_noise_m", options.gps_vertical_noise_m},
                  {"altitude_drift_m", options.gps_altitude_drift_m}};
  truth["images"] = images;
  truth["satellite"] = SatelliteTruth(sat, sw, site, plan.gsd);
  truth["world"] = {{"half_extent_m", plan.world_options.half_extent_m},
                    {"num_buildings", world.buildings().size()},
                    {"num_trees", world.trees().size()},
                    {"num_ponds", world.ponds().size()},
                    {"texture", options.texture_path}};
  return truth;
}

// The folders searched for a preset NAME.json, in order: $GEOALIGN_PRESETS_DIR,
// <prefix>/share/geoalign/presets (prefix = the parent of the executable's
// folder, or of libexec/geoalign/), the source tree's samples/ (a build tree).
std::vector<fs::path> PresetDirs() {
  std::vector<fs::path> dirs;
  if (const char* env = std::getenv("GEOALIGN_PRESETS_DIR"); env && *env) dirs.emplace_back(env);
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec && exe.has_parent_path()) {
    dirs.push_back(exe.parent_path().parent_path() / "share" / "geoalign" / "presets");
    // The whole program is <prefix>/libexec/geoalign/geoalign-full.
    dirs.push_back(exe.parent_path().parent_path().parent_path() / "share" / "geoalign" /
                   "presets");
  }
#ifdef GEOALIGN_SOURCE_DIR
  dirs.push_back(fs::path(GEOALIGN_SOURCE_DIR) / "samples");
#endif
  return dirs;
}

}  // namespace

bool SynthSurveyOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& m) {
    if (error) *error = m;
    return false;
  };
  if (out_dir.empty()) return fail("--out is required");
  if (!(std::abs(lat_deg) <= 84 && std::abs(lon_deg) <= 180))
    return fail("--lat must be within +-84 (UTM) and --lon within +-180");
  if (!camera.IsValid(error) || !flight.IsValid(error)) return false;
  if (gps != "noisy" && gps != "none") return fail("--gps must be 'noisy' or 'none'");
  if (!(gps_noise_m >= 0 && gps_vertical_noise_m >= 0 && gps_altitude_drift_m >= 0))
    return fail("GPS noise and drift must be >= 0");
  if (!(slope_percent >= 0 && slope_percent <= 30)) return fail("--slope-percent must be in 0..30");
  if (xmp != "none" && xmp != "dji") return fail("--xmp must be 'none' or 'dji'");
  if (!(baro_drift_m >= 0 && gimbal_noise_deg >= 0 && gimbal_bias_deg >= 0))
    return fail("XMP noise, drift and bias must be >= 0");
  if (!(satellite_gsd_m >= 0.05 && satellite_gsd_m <= 100))
    return fail("--satellite-gsd must be in 0.05..100 m");
  if (!(satellite_extent_factor >= 1 && satellite_extent_factor <= 20))
    return fail("satellite extent factor must be in 1..20");
  if (satellite_buildings_removed < 0 || satellite_buildings_added < 0)
    return fail("building changes must be >= 0");
  if (jpeg_quality < 10 || jpeg_quality > 100) return fail("--jpeg-quality must be in 10..100");
  if (photo_samples_per_axis < 1 || photo_samples_per_axis > 8)
    return fail("photo samples must be in 1..8");
  if (relief_m < 0 || building_density < 0 || tree_density < 0 || num_ponds < 0)
    return fail("world parameters must be >= 0");
  if (!(splat_spacing_m == 0 || (splat_spacing_m >= 0.05 && splat_spacing_m <= 20)))
    return fail("--splat-spacing must be 0 (no splats) or in 0.05..20 m");
  return true;
}

void ApplySynthOptionsJson(const Json& j, SynthSurveyOptions* o) {
  for (auto it = j.begin(); it != j.end(); ++it) {
    const std::string& k = it.key();
    const Json& v = it.value();
    try {
      if (k == "comment")
        continue;
      else if (k == "seed")
        o->seed = v.get<uint64_t>();
      else if (k == "lat")
        o->lat_deg = v.get<double>();
      else if (k == "lon")
        o->lon_deg = v.get<double>();
      else if (k == "origin_height_m")
        o->origin_height_m = v.get<double>();
      else if (k == "flight")
        o->flight.pattern = FlightPatternFromName(v.get<std::string>());
      else if (k == "num_images")
        o->flight.num_images = v.get<int>();
      else if (k == "altitude_m")
        o->flight.altitude_m = v.get<double>();
      else if (k == "altitude_end_m")
        o->flight.altitude_end_m = v.get<double>();
      else if (k == "front_overlap")
        o->flight.front_overlap = v.get<double>();
      else if (k == "side_overlap")
        o->flight.side_overlap = v.get<double>();
      else if (k == "heading_deg")
        o->flight.heading_deg = v.get<double>();
      else if (k == "tilt_deg")
        o->flight.tilt_deg = v.get<double>();
      else if (k == "radius_m")
        o->flight.radius_m = v.get<double>();
      else if (k == "spiral_turns")
        o->flight.spiral_turns = v.get<double>();
      else if (k == "attitude_noise_deg")
        o->flight.attitude_noise_deg = v.get<double>();
      else if (k == "altitude_noise_m")
        o->flight.altitude_noise_m = v.get<double>();
      else if (k == "width")
        o->camera.width = v.get<int>();
      else if (k == "height")
        o->camera.height = v.get<int>();
      else if (k == "focal_px")
        o->camera.focal_px = v.get<double>();
      else if (k == "k1")
        o->camera.k1 = v.get<double>();
      else if (k == "k2")
        o->camera.k2 = v.get<double>();
      else if (k == "sensor_width_mm")
        o->camera.sensor_width_mm = v.get<double>();
      else if (k == "make")
        o->make = v.get<std::string>();
      else if (k == "model")
        o->model = v.get<std::string>();
      else if (k == "gps")
        o->gps = v.get<std::string>();
      else if (k == "gps_noise_m")
        o->gps_noise_m = v.get<double>();
      else if (k == "gps_vertical_noise_m")
        o->gps_vertical_noise_m = v.get<double>();
      else if (k == "satellite_gsd_m")
        o->satellite_gsd_m = v.get<double>();
      else if (k == "satellite_extent_factor")
        o->satellite_extent_factor = v.get<double>();
      else if (k == "satellite_buildings_removed")
        o->satellite_buildings_removed = v.get<int>();
      else if (k == "satellite_buildings_added")
        o->satellite_buildings_added = v.get<int>();
      else if (k == "satellite_off_nadir_deg")
        o->satellite_off_nadir_deg = v.get<double>();
      else if (k == "satellite_jpeg_quality")
        o->satellite_jpeg_quality = v.get<int>();
      else if (k == "relief_m")
        o->relief_m = v.get<double>();
      else if (k == "slope_percent")
        o->slope_percent = v.get<double>();
      else if (k == "slope_azimuth_deg")
        o->slope_azimuth_deg = v.get<double>();
      else if (k == "gps_altitude_drift_m")
        o->gps_altitude_drift_m = v.get<double>();
      else if (k == "xmp")
        o->xmp = v.get<std::string>();
      else if (k == "baro_drift_m")
        o->baro_drift_m = v.get<double>();
      else if (k == "gimbal_noise_deg")
        o->gimbal_noise_deg = v.get<double>();
      else if (k == "gimbal_bias_deg")
        o->gimbal_bias_deg = v.get<double>();
      else if (k == "building_density")
        o->building_density = v.get<double>();
      else if (k == "tree_density")
        o->tree_density = v.get<double>();
      else if (k == "num_ponds")
        o->num_ponds = v.get<int>();
      else if (k == "texture")
        o->texture_path = v.get<std::string>();
      else if (k == "photo_samples_per_axis")
        o->photo_samples_per_axis = v.get<int>();
      else if (k == "jpeg_quality")
        o->jpeg_quality = v.get<int>();
      else if (k == "photo_noise_sigma")
        o->photo_noise_sigma = v.get<double>();
      else if (k == "splat_spacing_m")
        o->splat_spacing_m = v.get<double>();
      else
        throw std::invalid_argument("unknown field '" + k + "'");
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
  j["altitude_noise_m"] = o.flight.altitude_noise_m;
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
  j["slope_percent"] = o.slope_percent;
  j["slope_azimuth_deg"] = o.slope_azimuth_deg;
  j["gps_altitude_drift_m"] = o.gps_altitude_drift_m;
  j["xmp"] = o.xmp;
  j["baro_drift_m"] = o.baro_drift_m;
  j["gimbal_noise_deg"] = o.gimbal_noise_deg;
  j["gimbal_bias_deg"] = o.gimbal_bias_deg;
  j["building_density"] = o.building_density;
  j["tree_density"] = o.tree_density;
  j["num_ponds"] = o.num_ponds;
  j["texture"] = o.texture_path;
  j["photo_samples_per_axis"] = o.photo_samples_per_axis;
  j["jpeg_quality"] = o.jpeg_quality;
  j["photo_noise_sigma"] = o.photo_noise_sigma;
  j["splat_spacing_m"] = o.splat_spacing_m;
  return j;
}

std::string FindSynthPreset(const std::string& name_or_path) {
  if (name_or_path.size() > 5 && name_or_path.substr(name_or_path.size() - 5) == ".json") {
    if (!fs::exists(name_or_path)) throw BadInput(name_or_path, "no such preset file");
    return name_or_path;
  }
  std::string tried;
  for (const fs::path& d : PresetDirs()) {
    const fs::path p = d / (name_or_path + ".json");
    std::error_code ec;
    if (fs::is_regular_file(p, ec)) return p.string();
    tried += (tried.empty() ? "" : ", ") + d.string();
  }
  throw BadInput(
      "preset '" + name_or_path + "'",
      "no " + name_or_path + ".json in " + (tried.empty() ? std::string("any folder") : tried));
}

SynthSurveyReport GenerateSynthSurvey(const SynthSurveyOptions& options_in,
                                      const ProgressCallback& progress) {
  const Stopwatch total;
  SynthSurveyOptions options = options_in;
  std::string error;
  if (!options.IsValid(&error)) throw UsageError(error);
  const fs::path out(options.out_dir);
  std::error_code ec;
  fs::create_directories(out / "images", ec);
  if (ec) throw BadInput(out.string(), "cannot create the output folder: " + ec.message());

  // 1. The site (moved into a draped raster if needs be).
  const std::unique_ptr<GeoRaster> texture_raster = OpenTextureAndPlaceSite(&options);
  const UtmZone zone = UtmZoneFor(options.lat_deg, options.lon_deg);
  const Site site{zone, UtmFromWgs84(options.lat_deg, options.lon_deg, zone)};

  // 2. The flight, then the world it implies.
  ReportProgress(progress, "world", 0, 1, "planning the flight and the world");
  const SurveyPlan plan = PlanSurvey(options);
  const Stopwatch t_world;
  const SurveyWorld sw = BuildSurveyWorld(options, plan.world_options, texture_raster.get(), site);
  SynthSurveyReport report;
  report.time_world_s = t_world.Seconds();
  ReportProgress(progress, "world", 1, 1,
                 std::to_string(sw.world.buildings().size()) + " buildings, " +
                     std::to_string(sw.world.trees().size()) + " trees");

  // 3. Photos.
  const Stopwatch t_photos;
  const Json images =
      WritePhotos(options, plan.poses, sw, site, out, &report.image_paths, progress);
  report.time_photos_s = t_photos.Seconds();

  // 4. Satellite image of another day, in the site's UTM CRS.
  const Stopwatch t_sat;
  ReportProgress(progress, "satellite", 0, 1, "rendering");
  const SatelliteOutput sat = WriteSatellite(options, plan, sw, site, out);
  report.time_satellite_s = t_sat.Seconds();
  ReportProgress(progress, "satellite", 1, 1, sat.path.string());

  // 5. The world as splats, when asked for.
  if (options.splat_spacing_m > 0) {
    SynthSplatOptions so;
    so.center = options.flight.center;
    so.half_extent_m = plan.flight_half * 1.1;
    so.spacing_m = options.splat_spacing_m;
    so.num_threads = options.num_threads;
    const GaussianSplats splats =
        SynthWorldSplats(sw.world, *sw.caster, SurveyDayLook(options.seed), so);
    report.splats_path = (out / "splats_world.ply").string();
    report.num_splats = static_cast<int>(splats.size());
    WriteSplatsPly(report.splats_path, splats,
                   {"geoalign synth: the world as splats, frame world (truth.json)"});
  }

  // 6. The DEM, 7. the truth and the effective options.
  WriteTruthDem(options, plan.world_options, sw.world, site, out);
  const fs::path truth_path = out / "truth.json";
  WriteJsonFileAtomic(truth_path, TruthJson(options, plan, sw, site, images, sat));
  WriteJsonFileAtomic(out / "synth_options.json", SynthOptionsToJson(options));

  report.out_dir = out.string();
  report.num_images = static_cast<int>(plan.poses.size());
  report.satellite_path = sat.path.string();
  report.truth_path = truth_path.string();
  report.epsg = zone.Epsg();
  report.flight_half_extent_m = plan.flight_half;
  report.satellite_gsd_m = plan.gsd;
  report.satellite_width = sat.sat.view.width;
  report.satellite_height = sat.sat.view.height;
  report.time_total_s = total.Seconds();
  return report;
}

}  // namespace geoalign
