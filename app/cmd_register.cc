#include <algorithm>
#include <cmath>
#include <optional>

#include "app/cli.h"
#include "app/commands.h"
#include "core/cancel.h"
#include "core/error.h"
#include "core/json_io.h"
#include "georef/raster.h"
#include "pipeline/register_io.h"
#include "register/query_image.h"
#include "register/register.h"

namespace geoalign {

int RunRegister(int argc, char** argv) {
  CLI::App app("Register a nadir image to a georeferenced satellite raster", "register");
  CommonFlags common;
  AddCommonFlags(&app, &common);
  std::string query, satellite, out, feature = "rootsift";
  std::optional<double> query_gsd, yaw_deg, prior_lat, prior_lon, prior_radius_m;
  double yaw_tolerance_deg = 10.0;
  RegisterOptions options;
  bool no_dense = false;
  bool no_dense_search = false;
  std::string index_cache = DefaultIndexCacheDir();
  bool no_index_cache = false;
  app.add_option("--query", query, "Nadir image (photo or render; PNG alpha = valid pixels)")
      ->required();
  app.add_option("--satellite", satellite, "Georeferenced raster (GeoTIFF, world file, ...)")
      ->required();
  app.add_option("--out", out, "REG.json (the overlay REG.overlay.jpg is written beside it)")
      ->required();
  app.add_option("--query-gsd", query_gsd, "Ground metres per query pixel (scale known to ~20%)");
  app.add_option("--yaw-deg", yaw_deg,
                 "Compass bearing of the query's top edge, degrees clockwise from north");
  app.add_option("--yaw-tolerance-deg", yaw_tolerance_deg, "Uncertainty of --yaw-deg")
      ->capture_default_str();
  app.add_option("--prior-lat", prior_lat, "Where the query centre should lie: latitude");
  app.add_option("--prior-lon", prior_lon, "... longitude");
  app.add_option("--prior-radius-m", prior_radius_m, "... within this many metres");
  app.add_option("--feature", feature, "rootsift, sift, akaze or orb")->capture_default_str();
  app.add_option("--rotation-steps", options.rotation_steps, "Rotation sectors of the sweep")
      ->capture_default_str();
  app.add_option("--min-confidence", options.min_confidence, "The gate")->capture_default_str();
  app.add_flag("--no-dense", no_dense,
               "Skip the dense (orientation-field) refinement of a feature answer");
  app.add_flag("--no-dense-search", no_dense_search,
               "Features only: no orientation-field search when the features find no answer");
  AddIndexCacheFlags(&app, &index_cache, &no_index_cache);
  if (auto code = ParseCommandLine(&app, argc, argv)) return *code;
  if (!ParseFeatureType(feature, &options.features.type))
    throw UsageError("--feature: unknown '" + feature + "'");
  if (prior_lat.has_value() != prior_lon.has_value())
    throw UsageError("--prior-lat and --prior-lon go together");
  if (prior_radius_m && !prior_lat)
    throw UsageError("--prior-radius-m needs --prior-lat/--prior-lon");
  if (prior_lat && (!(std::abs(*prior_lat) <= 90) || !(std::abs(*prior_lon) <= 180)))
    throw UsageError("--prior-lat must be in -90..90 and --prior-lon in -180..180 degrees");
  if (prior_radius_m && !(*prior_radius_m > 0 && *prior_radius_m <= 2e7))
    throw UsageError("--prior-radius-m must be in (0, 2e7] metres");
  RequireReadableFile(query, "--query");
  RequireReadableFile(satellite, "--satellite");
  RequireOutputPath(out, "--out", {query, satellite});
  CliSession session(common);
  InstallInterruptHandlers();  // SIGINT/SIGTERM: stop at the search's next safe point (130/143)
  options.dense_refine = !no_dense;
  options.dense_search = !no_dense_search;
  options.num_threads = common.threads;
  options.features.num_threads = common.threads;
  std::string error;
  if (!options.IsValid(&error)) throw UsageError(error);

  const QueryImage q = LoadQueryImage(query);  // its declared size checked before decoding
  {
    const int short_side = std::min(q.image.width, q.image.height);
    const int long_side = std::max(q.image.width, q.image.height);
    if (short_side < 16 || long_side > 100 * short_side) {
      throw BadInput(query, "the image is " + std::to_string(q.image.width) + " x " +
                                std::to_string(q.image.height) +
                                " pixels: registration needs at least 16 on each side and a "
                                "long side under 100 times the short one");
    }
  }
  const std::unique_ptr<GeoRaster> raster = GeoRaster::Open(satellite);
  RegistrationHints hints;
  Eigen::Vector2d gsd_at(raster->Width() / 2.0, raster->Height() / 2.0);
  if (prior_lat) {
    const Eigen::Vector2d px = raster->PixelFromCrs(raster->CrsFromWgs84({*prior_lat, *prior_lon}));
    if (!std::isfinite(px.x()) || !std::isfinite(px.y()))
      throw UsageError("--prior-lat/--prior-lon: not a position on the raster");
    gsd_at = px;
    hints.prior_center_px = px;
  }
  const double sat_gsd = raster->GroundGsdAt(gsd_at);
  if (query_gsd) {
    if (!(*query_gsd > 0)) throw UsageError("--query-gsd must be > 0");
    hints.scale = *query_gsd / sat_gsd;
  }
  if (yaw_deg) {
    hints.rotation_deg = WrapDegrees360(-*yaw_deg);
    hints.rotation_tolerance_deg = yaw_tolerance_deg;
  }
  if (prior_lat) hints.prior_radius_px = (prior_radius_m ? *prior_radius_m : 100.0) / sat_gsd;
  if (!hints.IsValid(&error)) throw UsageError(error);

  IndexCacheOptions cache;
  if (!no_index_cache) cache = {index_cache, satellite};
  SatelliteIndex index(*raster, options, cache);
  const RegistrationReport report =
      Register(q.image, q.mask, *raster, hints, options, session.progress(), &index);
  Json json = RegistrationReportToJson(report, *raster);
  json["index_cache"] = IndexCacheReportToJson(index.cache_report());
  const std::filesystem::path overlay = OverlayPathFor(out);
  if (WriteRegistrationOverlay(overlay, q.image, q.mask, *raster, report)) {
    json["overlay"] = overlay.filename().string();
  }
  json["query"] = {{"path", query}, {"width", q.image.width}, {"height", q.image.height}};
  json["satellite"]["ground_gsd_m"] = sat_gsd;
  Json h = Json::object();
  if (hints.scale) h["scale"] = *hints.scale;
  if (yaw_deg) h["yaw_deg"] = *yaw_deg, h["yaw_tolerance_deg"] = yaw_tolerance_deg;
  if (prior_lat)
    h["prior_lat"] = *prior_lat, h["prior_lon"] = *prior_lon,
    h["prior_radius_px"] = hints.prior_radius_px;
  json["hints"] = h;
  json["options"] = RegisterOptionsJson(options);
  WriteJsonFileAtomic(out, json);
  if (!report.ok()) throw NoAnswer("registration rejected: " + report.reason);
  return 0;
}

}  // namespace geoalign
