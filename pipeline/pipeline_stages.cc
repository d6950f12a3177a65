#include "pipeline/pipeline_stages.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <map>
#include <optional>
#include <sstream>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/format.h"
#include "core/log.h"
#include "core/nadir_view.h"
#include "georef/geodesy.h"
#include "georef/raster.h"
#include "pipeline/register_io.h"
#include "reconstruct/gps_prior.h"
#include "reconstruct/workspace.h"
#include "register/query_image.h"

namespace geoalign {

namespace fs = std::filesystem;

Json ReconstructStageFigures(const ReconstructReport& r) {
  Json f;
  f["photos_found"] = r.num_files;
  f["photos_used"] = static_cast<int>(r.scan.images.size());
  f["photos_registered"] = static_cast<int>(r.registered.size());
  f["points"] = r.num_points;
  f["models"] = static_cast<int>(r.models.size());
  f["gps_prior"] = r.gps_prior && r.gps_prior->success ? "yes" : "no";
  f["colmap_time_s"] = r.colmap_time_s;
  return f;
}

// ---------------------------------------------------------------- register

Json RegisterStageOptionsJson(const PipelineOptions& o) {
  const RegisterOptions& r = o.registration;
  Json j;
  j["features"] = FeatureTypeName(r.features.type);
  j["rotation_steps"] = r.rotation_steps;
  j["min_scale"] = r.min_scale;
  j["max_scale"] = r.max_scale;
  j["min_confidence"] = r.min_confidence;
  j["dense_refine"] = r.dense_refine;
  j["dense_search"] = r.dense_search;
  j["seed"] = r.seed;
  j["use_gps_prior"] = o.use_gps_prior;
  j["prior_lat"] = o.prior_lat ? Json(*o.prior_lat) : Json();
  j["prior_lon"] = o.prior_lon ? Json(*o.prior_lon) : Json();
  j["prior_radius_m"] = o.prior_radius_m;
  return j;
}

namespace {

// Compass bearing (degrees clockwise from north) of the raster's "up" (-y) at a pixel.
double RasterUpBearingDeg(const GeoRaster& raster, const Eigen::Vector2d& px) {
  const LatLon a = raster.Wgs84FromPixel(px);
  const LatLon b = raster.Wgs84FromPixel(px - Eigen::Vector2d(0, 10));
  const double lat = RadFromDeg(0.5 * (a.lat + b.lat));
  const double dn = b.lat - a.lat;
  const double de = (b.lon - a.lon) * std::cos(lat);
  return DegFromRad(std::atan2(de, dn));
}

// The GPS prior of reconstruct.json, or nullopt (with a warning when it is
// there but unusable: registration then searches without it).
std::optional<GpsPriorReport> UsableGpsPrior(const fs::path& reconstruct_json) {
  const Json rec = ReadJsonFile(reconstruct_json);  // unreadable: bad input
  try {
    return GpsPriorReportFromJson(rec.contains("gps_prior") ? rec["gps_prior"] : Json());
  } catch (const std::exception& e) {
    LogWarning(reconstruct_json.string() + ": GPS prior unusable, searching without it (" +
               e.what() + ")");
    return std::nullopt;
  }
}

// Scale, heading and position hints from the GPS prior.
void AddGpsPriorHints(const PipelineOptions& o, const GpsPriorReport& gps, const NadirView& view,
                      const GeoRaster& raster, RegistrationHints* hints, Json* notes) {
  const LocalEnu enu(gps.origin_lat_deg, gps.origin_lon_deg, gps.origin_h_m);
  const Eigen::Vector3d center_enu =
      gps.enu_from_leveled * Eigen::Vector3d(view.center.x(), view.center.y(), 0.0);
  const Eigen::Vector3d lla = enu.Wgs84FromEnu(center_enu);
  const Eigen::Vector2d center_px = raster.PixelFromCrs(raster.CrsFromWgs84({lla.x(), lla.y()}));
  if (!(center_px.x() >= 0 && center_px.y() >= 0 && center_px.x() < raster.Width() &&
        center_px.y() < raster.Height())) {
    throw NoAnswer("the photos' GPS puts the flight at " + std::to_string(lla.x()) + ", " +
                   std::to_string(lla.y()) + ", outside the satellite raster " + raster.path());
  }
  const double sat_gsd = raster.GroundGsdAt(center_px);
  const double query_gsd_m = view.gsd * gps.enu_from_leveled.scale;
  const double yaw = gps.heading_deg;
  const double up = RasterUpBearingDeg(raster, center_px);
  hints->scale = query_gsd_m / sat_gsd;
  hints->scale_tolerance = 0.2;
  hints->rotation_deg = WrapDegrees360(-(yaw - up));
  hints->rotation_tolerance_deg = o.gps_yaw_tolerance_deg;
  hints->prior_center_px = center_px;
  hints->prior_radius_px =
      std::max(o.gps_radius_floor_m, 3.0 * gps.rms_residual_m + 20.0) / sat_gsd;
  (*notes)["gps_prior"] = {{"query_gsd_m", query_gsd_m}, {"satellite_gsd_m", sat_gsd},
                           {"heading_deg", yaw},         {"center_lat", lla.x()},
                           {"center_lon", lla.y()},      {"radius_px", hints->prior_radius_px}};
}

// Registration hints for the nadir render: the GPS prior (scale, heading,
// position) and the user's position hint.
RegistrationHints HintsForRender(const PipelineOptions& o, const fs::path& ws,
                                 const NadirView& view, const GeoRaster& raster, Json* notes) {
  RegistrationHints hints;
  const fs::path reconstruct_json = ws / "reconstruct.json";
  if (o.use_gps_prior && fs::exists(reconstruct_json)) {
    if (const std::optional<GpsPriorReport> gps = UsableGpsPrior(reconstruct_json)) {
      try {
        AddGpsPriorHints(o, *gps, view, raster, &hints, notes);
      } catch (const Error&) {
        throw;  // a decided answer (e.g. the flight is outside the raster), not a bad prior
      } catch (const std::exception& e) {
        LogWarning(reconstruct_json.string() + ": GPS prior unusable, searching without it (" +
                   e.what() + ")");
      }
    }
  }
  if (o.prior_lat) {
    const Eigen::Vector2d px =
        raster.PixelFromCrs(raster.CrsFromWgs84({*o.prior_lat, *o.prior_lon}));
    hints.prior_center_px = px;
    hints.prior_radius_px = o.prior_radius_m / raster.GroundGsdAt(px);
    (*notes)["user_prior"] = {
        {"lat", *o.prior_lat}, {"lon", *o.prior_lon}, {"radius_m", o.prior_radius_m}};
  }
  return hints;
}

}  // namespace

namespace {

// q1_from_q2: pixels of view `b` into pixels of view `a` (both sample the
// same model XY, +Y up, so the map is a scaling and a shift).
Sim2 PixelAFromPixelB(const NadirView& a, const NadirView& b) {
  const Eigen::Vector2d t = a.PixelFromModel(b.ModelFromPixel(Eigen::Vector2d::Zero()));
  return Sim2(b.gsd / a.gsd, 0.0, t);
}

// The render again at the aim's resolution, registered around `first` (its
// answer carried into the new pixels, verified there at full detail). Adopts
// the new render and answer only when that registration confirms; `note`
// says what happened.
void FollowSatelliteResolution(const PipelineOptions& o, const fs::path& ws,
                               const GeoRaster& raster, const RegistrationHints& hints,
                               const ProgressCallback& progress, SatelliteIndex* index,
                               NadirView* view, RegistrationReport* report, Json* note) {
  const fs::path png = ws / "nadir.follow.png";
  const fs::path json = fs::path(png).replace_extension(".json");
  const double first_scale = report->scale;
  const NadirView next = RenderWorkspaceNadir(
      o, ws, view->gsd * o.render_follow_scale / first_scale, png, progress, nullptr);
  RegistrationHints around = hints;
  around.satellite_from_query_prior = report->satellite_from_query * PixelAFromPixelB(*view, next);
  around.prior_radius_px = std::max(
      4.0, 0.02 * around.satellite_from_query_prior->scale * std::max(next.width, next.height));
  around.rotation_tolerance_deg = 2.0;
  around.scale_tolerance = 0.05;
  const QueryImage q = LoadQueryImage(png.string());
  RegistrationReport second =
      Register(q.image, q.mask, raster, around, o.registration, progress, index);
  (*note)["first_scale"] = first_scale;
  (*note)["rendered"] = {{"width", next.width}, {"height", next.height}, {"gsd", next.gsd}};
  std::error_code ec;
  if (second.ok()) {
    fs::rename(png, ws / "nadir.png");
    fs::rename(json, ws / "nadir.json");
    (*note)["adopted"] = true;
    *view = next;
    *report = std::move(second);
  } else {
    fs::remove(png, ec);
    fs::remove(json, ec);
    (*note)["adopted"] = false;
    (*note)["why_not"] = second.reason;
  }
}

}  // namespace

Json RunRegisterStage(const PipelineOptions& o, const fs::path& satellite, const fs::path& ws,
                      const ProgressCallback& progress) {
  const auto raster = GeoRaster::Open(satellite.string());
  std::string source;
  NadirView view = ReadNadirViewJson((ws / "nadir.json").string(), nullptr, &source);
  CheckNadirImageMatches((ws / "nadir.json").string(), (ws / "nadir.png").string());
  Json notes = Json::object();
  RegistrationHints hints = HintsForRender(o, ws, view, *raster, &notes);
  IndexCacheOptions cache;
  if (!o.index_cache_dir.empty()) cache = {o.index_cache_dir, satellite.string()};
  SatelliteIndex index(*raster, o.registration, cache);
  Json follow;
  // The GPS prior says the render's pixels are far from the satellite's:
  // render at the aim before registering.
  if (hints.scale && RenderScaleOffAim(o, *hints.scale)) {
    follow["predicted_scale"] = *hints.scale;
    view = RenderWorkspaceNadir(o, ws, view.gsd * o.render_follow_scale / *hints.scale,
                                ws / "nadir.png", progress, nullptr);
    follow["rendered"] = {{"width", view.width}, {"height", view.height}, {"gsd", view.gsd}};
    hints = HintsForRender(o, ws, view, *raster, &notes);
  }
  const QueryImage query = LoadQueryImage((ws / "nadir.png").string());
  RegistrationReport r =
      Register(query.image, query.mask, *raster, hints, o.registration, progress, &index);
  // The answer says so: render at the aim, register around the answer.
  if (r.ok() && follow.is_null() && RenderScaleOffAim(o, r.scale)) {
    FollowSatelliteResolution(o, ws, *raster, hints, progress, &index, &view, &r, &follow);
  }
  if (!follow.is_null()) notes["resolution"] = follow;
  Json j = RegistrationReportToJson(r, *raster);
  j["hints"] = notes;
  j["query_source"] = source;  // what the nadir render was made from
  j["index_cache"] = IndexCacheReportToJson(index.cache_report());
  WriteJsonFileAtomic(ws / "register.json", j);
  const bool rerendered = follow.is_object() && follow.value("adopted", false);
  const QueryImage shown = rerendered ? LoadQueryImage((ws / "nadir.png").string()) : query;
  WriteRegistrationOverlay(OverlayPathFor(ws / "register.json"), shown.image, shown.mask, *raster,
                           r);
  if (!r.ok()) throw NoAnswer("registration rejected: " + r.reason);
  Json f;
  f["mode"] = r.mode;
  f["confidence"] = r.confidence;
  f["num_inliers"] = r.num_inliers;
  f["inlier_ratio"] = r.inlier_ratio;
  f["residual_px"] = r.residual_px;
  f["scale"] = r.scale;
  f["rotation_deg"] = r.rotation_deg;
  if (!follow.is_null()) f["render_width"] = view.width;
  return f;
}

}  // namespace geoalign

namespace geoalign {

namespace {

Json ReadIfPresent(const fs::path& p) {
  std::error_code ec;
  if (!fs::exists(p, ec)) return Json();
  try {
    return ReadJsonFile(p);
  } catch (const std::exception&) {
    return Json();
  }
}

double MedianOf(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

// The cameras' spread over the ground (georef.json `uncertainty`): what was
// taken out, what is left, and from what, in percent of a camera's distance
// from the centre.
void SpreadSummary(const Json& u, Json* summary) {
  if (!u.contains("camera_spread_sigma_rel") || !u["camera_spread_sigma_rel"].is_number()) return;
  auto pct = [](double rel) { return std::round(rel * 1e4) / 1e2; };
  std::string from = "the lens profile";
  if (u.value("camera_spread_gps_rel", Json()).is_number()) from += ", the GPS";
  if (u.value("camera_spread_dem_rel", Json()).is_number()) from += ", the DEM";
  if (u.value("camera_spread_nadir_rel", Json()).is_number()) {
    const Json n = u.value("camera_spread_nadir", Json::object());
    from += n.value("reference", "nadir") == "gimbal" ? ", the photos' leans from their gimbal"
                                                      : ", the photos' leans from nadir";
  }
  Json& s = *summary;
  s["camera_spread_taken_out_pct"] = pct(u.value("camera_spread_correction_rel", 0.0));
  s["camera_spread_sigma_pct"] = pct(u["camera_spread_sigma_rel"].get<double>());
  s["camera_spread_from"] = from;
}

// The headline a person reads first: trusted or refused, and the error.
void Verdict(const RunReport& report, const Json& level, const std::vector<double>& sigmas,
             Json* summary) {
  Json& s = *summary;
  if (level.is_object() && level.contains("leveling")) {
    const Json& l = level["leveling"];
    s["levelled_on"] = l.value("up_source", "");
    if (l.contains("tilt_sigma_deg")) s["level_tilt_sigma_deg"] = l["tilt_sigma_deg"];
    s["ground_slope_deg"] = l.value("ground_slope_deg", 0.0);
  }
  if (report.status != "ok") {
    s["verdict"] = "refused: " + (report.reason.empty() ? report.status : report.reason);
    return;
  }
  if (sigmas.empty()) {
    s["verdict"] = "trusted (no error estimate: georef.json predates error bars)";
    return;
  }
  const double median = MedianOf(sigmas);
  const double worst = *std::max_element(sigmas.begin(), sigmas.end());
  s["camera_sigma_median_m"] = median;
  s["camera_sigma_max_m"] = worst;
  s["verdict"] = "trusted: cameras within about " + FormatFixed(median, median < 10 ? 1 : 0) +
                 " m (1 sigma, median; worst " + FormatFixed(worst, worst < 10 ? 1 : 0) + " m)";
  const int from_photo = s.value("cameras_from_photo", 0);
  if (from_photo > 0) {
    s["verdict"] = s["verdict"].get<std::string>() + "; " + std::to_string(from_photo) + " photo" +
                   (from_photo == 1 ? "" : "s") +
                   " the reconstruction left out located on their own (source photo)";
  }
}

// The satellite around the footprint with the footprint and cameras drawn.
cv::Mat MapFigure(const GeoRaster& raster, const Sim2& satellite_from_query, const NadirView& view,
                  const std::vector<Eigen::Vector2d>& cameras_leveled_xy,
                  const std::vector<double>& camera_sigma_px) {
  std::vector<Eigen::Vector2d> footprint;
  for (const auto& c : {Eigen::Vector2d(-0.5, -0.5), Eigen::Vector2d(view.width - 0.5, -0.5),
                        Eigen::Vector2d(view.width - 0.5, view.height - 0.5),
                        Eigen::Vector2d(-0.5, view.height - 0.5)}) {
    footprint.push_back(satellite_from_query * c);
  }
  Eigen::Vector2d lo = footprint[0], hi = footprint[0];
  for (const auto& p : footprint) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  const Eigen::Vector2d margin = (hi - lo) * 0.5 + Eigen::Vector2d(20, 20);
  lo -= margin;
  hi += margin;
  const int x0 = static_cast<int>(std::floor(lo.x())), y0 = static_cast<int>(std::floor(lo.y()));
  const int w = std::max(1, static_cast<int>(std::ceil(hi.x())) - x0);
  const int h = std::max(1, static_cast<int>(std::ceil(hi.y())) - y0);
  const double f = std::min(1.0, 1200.0 / std::max(w, h));
  const int ow = std::max(1, static_cast<int>(w * f)), oh = std::max(1, static_cast<int>(h * f));
  const RasterWindow win = raster.Read(x0, y0, w, h, ow, oh);
  cv::Mat rgb(win.image.height, win.image.width, win.image.channels == 1 ? CV_8UC1 : CV_8UC3,
              const_cast<uint8_t*>(win.image.data.data()));
  cv::Mat bgr;
  if (win.image.channels == 1) {
    cv::cvtColor(rgb, bgr, cv::COLOR_GRAY2BGR);
  } else {
    cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  }
  auto to_crop = [&](const Eigen::Vector2d& p) {
    return Eigen::Vector2d((p.x() - x0) * ow / w, (p.y() - y0) * oh / h);
  };
  std::vector<Eigen::Vector2d> fp_crop, cams_crop;
  for (const auto& p : footprint) fp_crop.push_back(to_crop(p));
  for (const auto& c : cameras_leveled_xy) {
    cams_crop.push_back(to_crop(satellite_from_query * view.PixelFromModel(c)));
  }
  std::vector<double> radii;
  radii.reserve(camera_sigma_px.size());
  for (double r : camera_sigma_px) radii.push_back(2.0 * r * ow / w);  // 2 sigma
  return DrawMapFigure(bgr, Eigen::Vector2d::Zero(), fp_crop, cams_crop, radii);
}

}  // namespace

void CompleteRunReport(const PipelineOptions& o, const fs::path& satellite, const fs::path& ws,
                       RunReport* report) {
  Json& s = report->summary;
  const Json rec = ReadIfPresent(ws / "reconstruct.json");
  if (rec.is_object()) {
    s["photos_found"] = rec.value("num_files", 0);
    s["photos_used"] = rec.value("num_images_used", 0);
    s["photos_registered"] = rec.value("num_registered", 0);
    s["points"] = rec.value("num_points", 0);
    s["gps_prior"] = rec.contains("gps_prior") && rec["gps_prior"].is_object()
                         ? rec["gps_prior"].value("status", "none")
                         : "none";
    if (rec.contains("warnings")) {
      for (const auto& w : rec["warnings"])
        report->warnings.push_back("reconstruct: " + w.get<std::string>());
    }
  }
  const Json reg = ReadIfPresent(ws / "register.json");
  if (reg.is_object()) {
    report->registration = reg;
    for (const char* k :
         {"confidence", "num_inliers", "inlier_ratio", "residual_px", "scale", "rotation_deg"}) {
      if (reg.contains(k)) s[std::string("registration_") + k] = reg[k];
    }
    if (reg.contains("center") && reg["center"].is_object()) {
      s["center_lat"] = reg["center"].value("lat", 0.0);
      s["center_lon"] = reg["center"].value("lon", 0.0);
    }
  }
  const Json nadir_json = ReadIfPresent(ws / "nadir.json");
  if (nadir_json.is_object()) s["render_source"] = nadir_json.value("source", "");
  const Json geo = ReadIfPresent(ws / "georef.json");
  if (geo.is_object()) {
    s["epsg"] = geo.value("epsg", 0);
    if (geo.contains("splats") && geo["splats"].is_object()) {
      s["splats"] = geo["splats"].value("source", "");  // the splat file the render used
    }
    if (geo.contains("warnings")) {
      for (const auto& w : geo["warnings"])
        report->warnings.push_back("georef: " + w.get<std::string>());
    }
    if (geo.contains("uncertainty") && geo["uncertainty"].is_object())
      SpreadSummary(geo["uncertainty"], &s);
  }
  std::map<std::string, double> sigma_by_image;  // the SfM cameras'
  std::vector<double> sigmas;
  const fs::path cameras_csv = ws / "outputs" / "cameras.csv";
  std::error_code ec;
  if (fs::exists(cameras_csv, ec)) {
    int from_sfm = 0, from_photo = 0;
    for (const GeolocatedCamera& c : ReadCamerasCsv(cameras_csv.string())) {
      if (c.source == "photo") {
        ++from_photo;
        continue;
      }
      ++from_sfm;
      sigma_by_image[c.image] = c.sigma_m;
      sigmas.push_back(c.sigma_m);
    }
    s["cameras_from_sfm"] = from_sfm;
    s["cameras_from_photo"] = from_photo;
    s["photos_georeferenced"] = report->status == "ok" ? from_sfm + from_photo : 0;
  } else {
    s["photos_georeferenced"] = 0;
  }
  Verdict(*report, ReadIfPresent(ws / "level.json"), sigmas, &s);
  double total = 0;
  for (const auto& st : report->stages) total += st.value("time_s", 0.0);
  s["time_s"] = total;

  // Pictures.
  const fs::path overlay = OverlayPathFor(ws / "register.json");
  if (fs::exists(overlay)) {
    report->figures.push_back(
        {"overlay", "The render warped onto the satellite image, with the inlier matches",
         cv::imread(overlay.string(), cv::IMREAD_COLOR)});
  }
  if (fs::exists(ws / "nadir.png")) {
    cv::Mat nadir = cv::imread((ws / "nadir.png").string(), cv::IMREAD_UNCHANGED);
    if (!nadir.empty() && nadir.channels() == 4) {  // no data as grey, not black
      cv::Mat bgr(nadir.size(), CV_8UC3, cv::Scalar(128, 128, 128));
      for (int y = 0; y < nadir.rows; ++y) {
        for (int x = 0; x < nadir.cols; ++x) {
          const cv::Vec4b p = nadir.at<cv::Vec4b>(y, x);
          const double a = p[3] / 255.0;
          cv::Vec3b& q = bgr.at<cv::Vec3b>(y, x);
          for (int c = 0; c < 3; ++c) q[c] = cv::saturate_cast<uchar>(p[c] * a + q[c] * (1 - a));
        }
      }
      nadir = bgr;
    }
    report->figures.push_back(
        {"nadir", "The nadir render of the levelled model (grey: no data)", nadir});
  }
  if (reg.is_object() && reg.value("status", "") == "ok" && fs::exists(ws / "nadir.json")) {
    try {
      const auto raster = GeoRaster::Open(satellite.string());
      const NadirView view = ReadNadirViewJson((ws / "nadir.json").string());
      const Sim2 sfq = Sim2FromJson(reg["satellite_from_query"], "satellite_from_query", 1e-3);
      std::vector<Eigen::Vector2d> cams;
      std::vector<double> sigma_px;
      const LeveledWorkspace lw = LoadLeveledWorkspace(ws);
      const double gsd = geo.is_object() ? geo.value("satellite_ground_gsd_m", 0.0) : 0.0;
      for (const auto& im : lw.images) {
        const Eigen::Vector3d c = im.cam_from_world.Inverse().translation;
        cams.push_back(c.head<2>());
        const auto it = sigma_by_image.find(im.name);
        sigma_px.push_back(it != sigma_by_image.end() && gsd > 0 ? it->second / gsd : 0.0);
      }
      report->figures.push_back(
          {"map",
           "Footprint (yellow) and cameras (red) on the satellite image at its own resolution; "
           "the circles are each camera's 2-sigma error",
           MapFigure(*raster, sfq, view, cams, sigma_px)});
    } catch (const std::exception& e) {
      report->warnings.push_back(std::string("map figure: ") + e.what());
    }
  }
  (void)o;
}

}  // namespace geoalign
