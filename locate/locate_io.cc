#include "locate/locate_io.h"

#include <cstdio>
#include <sstream>

#include "core/error.h"
#include "core/file_util.h"
#include "register/options_json.h"

namespace geoalign {

const char* const kLocationsCsvHeader =
    "image,status,lat,lon,alt_m,yaw_deg,pitch_deg,roll_deg,sigma_m,confidence,prior_shift_m";

namespace {

std::string Fixed(double v, int digits) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*f", digits, v);
  return buf;
}

// A CSV field: quoted when it holds a comma, quote or newline.
std::string CsvField(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string q = "\"";
  for (char c : s) q += c == '"' ? std::string("\"\"") : std::string(1, c);
  return q + "\"";
}

Json Optional(const std::optional<double>& v) { return v ? Json(*v) : Json(nullptr); }

Json LatLonJson(const std::optional<LatLon>& ll) {
  if (!ll) return nullptr;
  return {{"lat", ll->lat}, {"lon", ll->lon}};
}

// REG.json-like (contract.md `register`): null transform and centre when rejected.
Json RegistrationJson(const RegistrationReport& r, const GeoRaster& satellite) {
  Json j = {{"status", r.status},
            {"reason", r.reason},
            {"mode", r.mode},
            {"method", r.method},
            {"scale", r.scale},
            {"rotation_deg", r.rotation_deg},
            {"num_matches", r.num_matches},
            {"num_inliers", r.num_inliers},
            {"inlier_ratio", r.inlier_ratio},
            {"confidence", r.confidence},
            {"residual_px", r.residual_px},
            {"coverage", r.coverage},
            {"second_best_ratio", r.second_best_ratio},
            {"dense_score", r.dense_score},
            {"time_s", r.time_s}};
  j["confidence_terms"] = r.confidence_terms;
  j["satellite_from_query"] = nullptr;
  j["center"] = nullptr;
  if (r.ok()) {
    j["satellite_from_query"] = JsonFromSim2(r.satellite_from_query);
    const Eigen::Vector2d crs = satellite.CrsFromPixel(r.center_px);
    const LatLon ll = satellite.Wgs84FromCrs(crs);
    j["center"] = {{"x", r.center_px.x()},    {"y", r.center_px.y()}, {"lat", ll.lat},
                   {"lon", ll.lon},           {"crs_x", crs.x()},     {"crs_y", crs.y()},
                   {"epsg", satellite.Epsg()}};
  }
  Json hyps = Json::array();
  for (const auto& h : r.hypotheses)
    hyps.push_back({{"stage", h.stage},
                    {"rotation_deg", h.rotation_deg},
                    {"num_inliers", h.num_inliers},
                    {"verified_inliers", h.verified_inliers}});
  j["hypotheses"] = hyps;
  return j;
}

Json PoseJson(const LocatedPhoto& p) {
  if (!p.ok()) return nullptr;
  return {{"lat", p.lat},
          {"lon", p.lon},
          {"alt_m", Optional(p.alt_m)},
          {"yaw_deg", p.yaw_deg},
          {"pitch_deg", p.pitch_deg},
          {"roll_deg", p.roll_deg},
          {"sigma_m", p.sigma_m},
          {"sigma_source", p.sigma_source},
          {"method", p.pose_method},
          {"resection_inliers", p.resection_inliers},
          {"resection_rms_px", p.resection_rms_px},
          {"ground_height_m", Optional(p.ground_height_m)},
          {"height_above_ground_m", Optional(p.height_above_ground_m)},
          {"satellite_px", {p.satellite_px.x(), p.satellite_px.y()}},
          {"satellite_gsd_m", p.satellite_gsd_m},
          {"prior_shift_m", Optional(p.prior_shift_m)}};
}

}  // namespace

std::string LocationsCsv(const LocateReport& report) {
  std::ostringstream csv;
  csv << kLocationsCsvHeader << "\n";
  for (const LocatedPhoto& p : report.photos) {
    csv << CsvField(p.name) << "," << p.status << ",";
    if (p.ok()) {
      csv << Fixed(p.lat, 9) << "," << Fixed(p.lon, 9) << ","
          << (p.alt_m ? Fixed(*p.alt_m, 3) : std::string()) << "," << Fixed(p.yaw_deg, 3) << ","
          << Fixed(p.pitch_deg, 3) << "," << Fixed(p.roll_deg, 3) << "," << Fixed(p.sigma_m, 3)
          << ",";
    } else {
      csv << ",,,,,,,";
    }
    csv << (p.status == "failed" ? std::string() : Fixed(p.registration.confidence, 4)) << ",";
    csv << (p.ok() && p.prior_shift_m ? Fixed(*p.prior_shift_m, 3) : std::string()) << "\n";
  }
  return csv.str();
}

Json LocationsGeoJson(const LocateReport& report) {
  Json features = Json::array();
  for (const LocatedPhoto& p : report.photos) {
    Json props = {
        {"image", p.name},
        {"status", p.status},
        {"lat", p.ok() ? Json(p.lat) : Json(nullptr)},
        {"lon", p.ok() ? Json(p.lon) : Json(nullptr)},
        {"alt_m", p.ok() ? Optional(p.alt_m) : Json(nullptr)},
        {"yaw_deg", p.ok() ? Json(p.yaw_deg) : Json(nullptr)},
        {"pitch_deg", p.ok() ? Json(p.pitch_deg) : Json(nullptr)},
        {"roll_deg", p.ok() ? Json(p.roll_deg) : Json(nullptr)},
        {"sigma_m", p.ok() ? Json(p.sigma_m) : Json(nullptr)},
        {"confidence", p.status == "failed" ? Json(nullptr) : Json(p.registration.confidence)},
        {"prior_shift_m", p.ok() ? Optional(p.prior_shift_m) : Json(nullptr)},
        {"reason", p.reason}};
    Json geometry = nullptr;
    if (p.ok()) {
      Json coords = {p.lon, p.lat};
      if (p.alt_m) coords.push_back(*p.alt_m);
      geometry = {{"type", "Point"}, {"coordinates", coords}};
    }
    features.push_back({{"type", "Feature"}, {"geometry", geometry}, {"properties", props}});
  }
  return {{"type", "FeatureCollection"}, {"features", features}};
}

Json LocateOptionsToJson(const LocateOptions& o) {
  return {{"working_px", o.working_px},
          {"pitch_deg", Optional(o.pitch_deg)},
          {"roll_deg", Optional(o.roll_deg)},
          {"attitude_sigma_deg", o.attitude_sigma_deg},
          {"assumed_attitude_sigma_deg", o.assumed_attitude_sigma_deg},
          {"camera_model", o.camera_model},
          {"camera_params", o.camera_params},
          {"altitude_m", Optional(o.altitude_m)},
          {"ground_height_m", Optional(o.ground_height_m)},
          {"scale_tolerance", o.scale_tolerance},
          {"yaw_tolerance_deg", o.yaw_tolerance_deg},
          {"use_gps_prior", o.use_gps_prior},
          {"gps_radius_m", o.gps_radius_m},
          {"prior_lat", Optional(o.prior_lat)},
          {"prior_lon", Optional(o.prior_lon)},
          {"prior_radius_m", o.prior_radius_m},
          {"sequence_radius_m", o.sequence_radius_m},
          {"sequence_growth_m_per_s", o.sequence_growth_m_per_s},
          {"sequence_interval_s", o.sequence_interval_s},
          {"max_sequence_radius_m", o.max_sequence_radius_m},
          {"camera_width", o.camera_width},
          {"camera_height", o.camera_height},
          {"anchor_radius_m", o.anchor_radius_m},
          {"anchor_growth_m_per_s", o.anchor_growth_m_per_s},
          {"max_prior_shift_ratio", o.max_prior_shift_ratio},
          {"satellite_sigma_px", o.satellite_sigma_px},
          {"min_texture_std", o.min_texture_std},
          {"smoothing",
           {{"enabled", o.smoothing.enabled},
            {"min_fixes", o.smoothing.min_fixes},
            {"accel_sigma_m_s2", o.smoothing.accel_sigma_m_s2},
            {"flag_sigmas", o.smoothing.flag_sigmas},
            {"flag_min_m", o.smoothing.flag_min_m}}},
          {"resection", o.resection},
          {"resection_threshold_px", o.resection_threshold_px},
          {"min_resection_points", o.min_resection_points},
          {"max_resection_shift_ratio", o.max_resection_shift_ratio},
          {"registration", RegisterOptionsToJson(o.registration)}};
}

Json LocatedPhotoToJson(const LocatedPhoto& p, const GeoRaster& satellite) {
  Json j = {{"image", p.name},
            {"path", p.path},
            {"status", p.status},
            {"reason", p.reason},
            {"capture_time", p.capture_time},
            {"width", p.width},
            {"height", p.height},
            {"camera_source", p.camera_source}};
  j["attitude"] = {
      {"source", p.attitude_source}, {"tilt_deg", p.tilt_deg}, {"roll_deg", p.input_roll_deg}};
  j["yaw_hint"] =
      p.yaw_hint_deg ? Json{{"yaw_deg", *p.yaw_hint_deg}, {"source", p.yaw_source}} : Json(nullptr);
  j["height_hint"] = p.height_hint_m
                         ? Json{{"height_m", *p.height_hint_m}, {"source", p.height_source}}
                         : Json{{"height_m", nullptr}, {"source", p.height_source}};
  j["gps"] = LatLonJson(p.gps);
  if (p.gps) j["gps"]["alt_m"] = Optional(p.gps_altitude_m);
  j["prior"] = LatLonJson(p.prior);
  if (p.prior) j["prior"]["radius_m"] = p.prior_radius_m;
  j["prior_source"] = p.prior_source;
  if (p.yaw_hint_deg) j["yaw_hint"]["spread_deg"] = p.yaw_hint_spread_deg;
  j["registration"] =
      p.status == "failed" ? Json(nullptr) : RegistrationJson(p.registration, satellite);
  j["pose"] = PoseJson(p);
  j["track_residual_m"] = Optional(p.track_residual_m);
  j["timings_s"] = p.timings_s;
  return j;
}

Json LocateReportToJson(const LocateReport& report, const GeoRaster& satellite,
                        const DemRaster* dem, const LocateOptions& options) {
  Json photos = Json::array();
  for (const LocatedPhoto& p : report.photos) photos.push_back(LocatedPhotoToJson(p, satellite));
  Json j;
  j["satellite"] = {{"path", satellite.path()},
                    {"epsg", satellite.Epsg()},
                    {"width", satellite.Width()},
                    {"height", satellite.Height()}};
  j["dem"] = dem ? Json{{"path", dem->path()},
                        {"vertical_datum", dem->vertical_datum()},
                        {"assumed_datum", dem->assumed_datum()}}
                 : Json(nullptr);
  j["summary"] = {{"num_photos", report.photos.size()},
                  {"num_ok", report.num_ok},
                  {"num_rejected", report.num_rejected},
                  {"num_failed", report.num_failed},
                  {"num_track_checked", report.num_track_checked},
                  {"num_track_flagged", report.num_track_flagged},
                  {"time_s", report.time_s}};
  j["warnings"] = report.warnings;
  j["options"] = LocateOptionsToJson(options);
  j["photos"] = photos;
  return j;
}

std::vector<LocateFix> ReadLocateJson(const std::filesystem::path& path) {
  const Json j = ReadJsonFile(path);
  if (!j.is_object() || !j.contains("photos") || !j["photos"].is_array())
    throw BadInput(path.string(), "not a locate.json: no \"photos\" list");
  std::vector<LocateFix> fixes;
  for (const Json& p : j["photos"]) {
    try {
      LocateFix f;
      f.image = p.at("image").get<std::string>();
      f.status = p.at("status").get<std::string>();
      f.reason = p.value("reason", "");
      if (f.ok()) {
        const Json& pose = p.at("pose");
        f.lat = pose.at("lat").get<double>();
        f.lon = pose.at("lon").get<double>();
        if (pose.contains("alt_m") && !pose["alt_m"].is_null())
          f.alt_m = pose["alt_m"].get<double>();
        f.yaw_deg = pose.at("yaw_deg").get<double>();
        f.sigma_m = pose.at("sigma_m").get<double>();
      }
      fixes.push_back(std::move(f));
    } catch (const Json::exception& e) {
      throw BadInput(path.string(), std::string("a photo's entry is malformed: ") + e.what());
    }
  }
  return fixes;
}

void WriteLocateOutputs(const std::filesystem::path& out_dir, const LocateReport& report,
                        const GeoRaster& satellite, const DemRaster* dem,
                        const LocateOptions& options) {
  std::error_code ec;
  std::filesystem::create_directories(out_dir, ec);
  if (ec) throw BadInput(out_dir.string(), "cannot create the folder: " + ec.message());
  WriteFileAtomic(out_dir / "locations.csv", LocationsCsv(report));
  WriteJsonFileAtomic(out_dir / "locations.geojson", LocationsGeoJson(report));
  WriteJsonFileAtomic(out_dir / "locate.json", LocateReportToJson(report, satellite, dem, options));
  WriteFileAtomic(out_dir / "report.html", LocateReportHtml(report, satellite));
}

}  // namespace geoalign
