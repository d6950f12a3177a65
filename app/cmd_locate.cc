#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "app/cli.h"
#include "app/commands.h"
#include "core/cancel.h"
#include "core/error.h"
#include "core/log.h"
#include "georef/dem.h"
#include "georef/raster.h"
#include "locate/locate.h"
#include "locate/locate_io.h"

namespace geoalign {
namespace {

struct LocateFlags {
  std::string images, satellite, out, dem, dem_vertical = "auto", feature = "rootsift";
  bool no_gps_prior = false;
  bool resection = false;
  std::string index_cache = DefaultIndexCacheDir();
  bool no_index_cache = false;
};

void AddLocateFlags(CLI::App* app, LocateFlags* f, LocateOptions* o) {
  app->add_option("--images", f->images, "Folder of photos (jpg, png, tif)")->required();
  app->add_option("--satellite", f->satellite, "Georeferenced raster")->required();
  app->add_option("--out", f->out, "Output folder")->required();
  app->add_option("--dem", f->dem, "DEM/DSM raster: ground heights under the fixes");
  app->add_option("--dem-vertical", f->dem_vertical, "The DEM's heights: auto, ellipsoid, EPSG:N")
      ->capture_default_str();
  app->add_option("--pitch-deg", o->pitch_deg,
                  "Camera pitch of photos without XMP attitude (-90 = straight down)");
  app->add_option("--roll-deg", o->roll_deg,
                  "... and roll (positive: right side down, the axis towards the image left)");
  app->add_option("--altitude-m", o->altitude_m, "Camera height above the ground, every photo");
  app->add_option("--ground-height", o->ground_height_m,
                  "Ellipsoidal height of the ground plane (without --dem)");
  app->add_option("--camera", o->camera_model, "COLMAP camera model (e.g. SIMPLE_RADIAL)");
  app->add_option("--camera-params", o->camera_params, "Its parameters, comma separated")
      ->delimiter(',');
  app->add_flag("--no-gps-prior", f->no_gps_prior, "Ignore the photos' own EXIF GPS");
  app->add_option("--gps-radius-m", o->gps_radius_m, "Window around a photo's own GPS")
      ->capture_default_str();
  app->add_option("--prior-lat", o->prior_lat, "Area prior of the whole set: latitude");
  app->add_option("--prior-lon", o->prior_lon, "... longitude");
  app->add_option("--prior-radius-m", o->prior_radius_m, "... radius")->capture_default_str();
  app->add_option("--sequence-radius-m", o->sequence_radius_m,
                  "Window around the last fix of the sequence")
      ->capture_default_str();
  app->add_option("--sequence-growth-m-per-s", o->sequence_growth_m_per_s,
                  "... growing this much per second since it")
      ->capture_default_str();
  app->add_option("--working-px", o->working_px, "Stabilised view size (longer side)")
      ->capture_default_str();
  app->add_flag("--resection", f->resection, "Refine the ground-plane fix by spatial resection");
  app->add_option("--feature", f->feature, "rootsift, sift, akaze or orb")->capture_default_str();
  app->add_option("--min-confidence", o->registration.min_confidence, "Registration gate")
      ->capture_default_str();
}

}  // namespace

int RunLocate(int argc, char** argv) {
  CLI::App app("Localise every photo on its own against a georeferenced raster", "locate");
  CommonFlags common;
  AddCommonFlags(&app, &common);
  LocateFlags flags;
  LocateOptions options;
  AddLocateFlags(&app, &flags, &options);
  AddIndexCacheFlags(&app, &flags.index_cache, &flags.no_index_cache);
  if (auto code = ParseCommandLine(&app, argc, argv)) return *code;
  if (!ParseFeatureType(flags.feature, &options.registration.features.type))
    throw UsageError("--feature: unknown '" + flags.feature + "'");
  if (app.count("--prior-radius-m") && !options.prior_lat)
    throw UsageError("--prior-radius-m needs --prior-lat/--prior-lon");
  if ((app.count("--camera-params") > 0) != (app.count("--camera") > 0))
    throw UsageError("--camera and --camera-params go together");
  options.use_gps_prior = !flags.no_gps_prior;
  options.resection = flags.resection;
  if (!flags.no_index_cache) options.index_cache = {flags.index_cache, flags.satellite};
  options.registration.num_threads = common.threads;
  options.registration.features.num_threads = common.threads;
  std::string error;
  if (!options.IsValid(&error)) throw UsageError(error);
  RequireDirectory(flags.images, "--images");
  RequireReadableFile(flags.satellite, "--satellite");
  if (!flags.dem.empty()) RequireReadableFile(flags.dem, "--dem");

  CliSession session(common);
  InstallInterruptHandlers();  // SIGINT/SIGTERM: stop between photos, nothing written (130/143)
  const std::vector<std::filesystem::path> photos = ListPhotos(flags.images);
  const std::unique_ptr<GeoRaster> satellite = GeoRaster::Open(flags.satellite);
  // A raster of another place is bad input before any photo is registered.
  const std::string coverage =
      options.use_gps_prior ? CheckRasterCoversPhotos(photos, *satellite) : "";
  if (!coverage.empty()) LogWarning(coverage);
  std::unique_ptr<DemRaster> dem;
  if (!flags.dem.empty()) dem = DemRaster::Open(flags.dem, DemOptions{flags.dem_vertical});
  LocateReport report = LocatePhotos(photos, *satellite, dem.get(), options, session.progress());
  if (!coverage.empty()) report.warnings.push_back(coverage);
  ThrowIfInterrupted("before writing the outputs");  // the four files are written as a set
  WriteLocateOutputs(flags.out, report, *satellite, dem.get(), options);
  if (report.num_ok == 0)
    throw NoAnswer("no photo localised (" + std::to_string(report.num_rejected) + " rejected, " +
                   std::to_string(report.num_failed) + " failed); see " + flags.out +
                   "/locate.json");
  return 0;
}

}  // namespace geoalign
