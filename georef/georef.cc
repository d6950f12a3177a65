#include "georef/georef.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <stdexcept>

#include "core/error.h"
#include "core/format.h"
#include "core/log.h"
#include "core/options.h"
#include "core/umeyama.h"
#include "georef/crs.h"

namespace geoalign {

namespace {

// Runs `f` and turns std::invalid_argument / JSON type errors into BadInput naming `path`.
template <typename F>
auto NamingFile(const std::string& path, F&& f) -> decltype(f()) {
  try {
    return f();
  } catch (const Error&) {
    throw;
  } catch (const std::exception& e) {
    throw BadInput(path, e.what());
  }
}

double OptionalNumber(const Json& j, const std::string& key, double fallback) {
  if (!j.is_object() || !j.contains(key) || !j.at(key).is_number()) return fallback;
  return j.at(key).get<double>();
}

Eigen::Vector3d Vector3FromJson(const Json& j, const std::string& what) {
  return MatrixFromJson(Json::array({j}), 1, 3, what).row(0).transpose();
}

}  // namespace

RegistrationSummary ReadRegistrationJson(const std::string& path) {
  RegistrationSummary r;
  r.json = ReadJsonFile(path);
  return NamingFile(path, [&] {
    const Json& j = r.json;
    const Json& status = RequireField(j, "status");
    if (!status.is_string()) throw std::invalid_argument("field 'status' is not a string");
    r.status = status.get<std::string>();
    if (r.status != "ok" && r.status != "rejected") {
      throw std::invalid_argument("status must be \"ok\" or \"rejected\", not \"" + r.status +
                                  "\"");
    }
    if (j.contains("reason") && j["reason"].is_string()) r.reason = j["reason"].get<std::string>();
    if (r.status == "ok" || !RequireField(j, "satellite_from_query").is_null()) {
      r.satellite_from_query =
          MatrixFromJson(RequireField(j, "satellite_from_query"), 2, 3, "satellite_from_query");
    }
    r.scale = OptionalNumber(j, "scale", 0);
    r.rotation_deg = OptionalNumber(j, "rotation_deg", 0);
    r.inlier_ratio = OptionalNumber(j, "inlier_ratio", 0);
    r.confidence = OptionalNumber(j, "confidence", 0);
    r.residual_px = OptionalNumber(j, "residual_px", 0);
    r.num_matches = static_cast<int>(OptionalNumber(j, "num_matches", 0));
    r.num_inliers = static_cast<int>(OptionalNumber(j, "num_inliers", 0));
    if (j.contains("uncertainty") && j["uncertainty"].is_object()) {
      const Json& u = j["uncertainty"];
      auto positive = [&](const char* key) -> std::optional<double> {
        if (!u.contains(key) || u[key].is_null()) return std::nullopt;
        const double v = u[key].get<double>();
        if (!(v >= 0) || !std::isfinite(v)) {
          throw std::invalid_argument(std::string("uncertainty.") + key + " must be >= 0");
        }
        return v;
      };
      r.center_sigma_px = positive("center_sigma_px");
      r.scale_sigma_rel = positive("scale_sigma_rel");
      r.rotation_sigma_deg = positive("rotation_sigma_deg");
      if (u.contains("method") && u["method"].is_string()) {
        r.uncertainty_method = u["method"].get<std::string>();
      }
    }
    if (r.status == "ok" && std::abs(r.satellite_from_query.leftCols<2>().determinant()) <= 0) {
      throw std::invalid_argument("satellite_from_query is singular");
    }
    return r;
  });
}

bool GeorefOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& m) {
    if (error) *error = m;
    return false;
  };
  if (output_epsg < 0) return fail("output_epsg must be 0 (UTM) or an EPSG code");
  if (ground_height_m && !std::isfinite(*ground_height_m))
    return fail("ground_height_m must be finite");
  if (ground_height_m && std::abs(*ground_height_m) > 10000)
    return fail("ground_height_m out of range");
  if (grid_samples < 3 || grid_samples > 101) return fail("grid_samples must be in 3..101");
  if (!(max_fit_residual_m > 0)) return fail("max_fit_residual_m must be positive");
  if (!(min_dem_coverage > 0 && min_dem_coverage <= 1))
    return fail("min_dem_coverage must be in (0, 1]");
  std::string why;
  if (!dem_tilt.IsValid(&why)) return fail("dem_tilt: " + why);
  if (!nadir_spread.IsValid(&why)) return fail("nadir_spread: " + why);
  if (!(std::isfinite(registration_floor_px) && registration_floor_px >= 0 &&
        registration_floor_px <= 10)) {
    return fail("registration_floor_px must be in [0, 10]");
  }
  return true;
}

double GeorefUncertainty::CameraSigmaM(const Eigen::Vector3d& leveled, double m_per_unit) const {
  const double height_m = std::max(0.0, leveled.z()) * m_per_unit;
  const double reach_m = (leveled.head<2>() - center_leveled).norm() * m_per_unit;
  const double tilt_m = RadFromDeg(tilt_sigma_deg) * height_m;
  const double similarity_m = reach_m * std::hypot(scale_sigma_rel, RadFromDeg(rotation_sigma_deg));
  const double spread_m = (leveled.head<2>() - camera_spread_center_leveled).norm() * m_per_unit *
                          camera_spread_sigma_rel;
  return std::sqrt(registration_sigma_m * registration_sigma_m + tilt_m * tilt_m +
                   similarity_m * similarity_m + spread_m * spread_m);
}

Eigen::Vector3d GeorefResult::Wgs84FromModel(const Eigen::Vector3d& model) const {
  return Enu().Wgs84FromEnu(enu_from_model * model);
}

Json JsonFromGeorefOptions(const GeorefOptions& o) {
  return {{"output_epsg", o.output_epsg},
          {"ground_height_m", o.ground_height_m ? Json(*o.ground_height_m) : Json()},
          {"min_dem_coverage", o.min_dem_coverage},
          {"grid_samples", o.grid_samples},
          {"max_fit_residual_m", o.max_fit_residual_m},
          {"dem_tilt",
           {{"enabled", o.dem_tilt.enabled},
            {"dem_systematic_sigma_m", o.dem_tilt.dem_systematic_sigma_m},
            {"model_shape_sigma_deg", o.dem_tilt.model_shape_sigma_deg},
            {"huber_m", o.dem_tilt.huber_m},
            {"max_points", o.dem_tilt.max_points},
            {"min_points", o.dem_tilt.min_points},
            {"max_independent_samples", o.dem_tilt.max_independent_samples}}}};
}

namespace {

Eigen::Vector2d Apply(const Eigen::Matrix<double, 2, 3>& m, const Eigen::Vector2d& p) {
  return Eigen::Vector2d(m.leftCols<2>() * p + m.col(2));
}

// Render pixel -> leveled XY and render pixel -> satellite pixel -> WGS84,
// and the grid over the render on which the exact chain is sampled.
struct RenderChain {
  const GeorefInputs& in;
  const GeoRaster& satellite;
  int n;  // grid samples per side
  Eigen::Matrix<double, 2, 3> leveled_from_pixel = in.nadir.ModelFromPixelMatrix();

  Eigen::Vector2d SatellitePixel(const Eigen::Vector2d& px) const {
    return Apply(in.registration.satellite_from_query, px);
  }
  LatLon LatLonOfRenderPixel(const Eigen::Vector2d& px) const {
    return satellite.Wgs84FromCrs(satellite.CrsFromPixel(SatellitePixel(px)));
  }
  Eigen::Vector2d GridPixel(int a, int b) const {
    return Eigen::Vector2d(-0.5 + in.nadir.width * (a / (n - 1.0)),
                           -0.5 + in.nadir.height * (b / (n - 1.0)));
  }
  Eigen::Vector2d CenterPixel() const {
    return Eigen::Vector2d(0.5 * (in.nadir.width - 1), 0.5 * (in.nadir.height - 1));
  }
};

// 1. Checks: valid options, an accepted registration.
void CheckGeorefInputs(const GeorefInputs& in, const GeorefOptions& options) {
  ThrowIfInvalid(options, "georef options");
  const RegistrationSummary& reg = in.registration;
  if (reg.status != "ok") {
    throw NoAnswer("registration was rejected" + (reg.reason.empty() ? "" : ": " + reg.reason) +
                   "; no georeference");
  }
}

// 3a. The median DEM height over the render's footprint: the levelled ground
// plane is the flight's dominant ground, not one spot of it.
void DemVerticalReference(const RenderChain& chain, const LatLon& center_ll,
                          const GeorefOptions& options, GeorefResult* out) {
  const DemRaster& dem = *chain.in.dem;
  const int n = chain.n;
  std::vector<double> heights;
  for (int a = 0; a < n; ++a) {
    for (int b = 0; b < n; ++b) {
      const LatLon ll = chain.LatLonOfRenderPixel(chain.GridPixel(a, b));
      if (const auto h = dem.EllipsoidalHeightAt(ll.lat, ll.lon)) heights.push_back(*h);
    }
  }
  if (heights.size() < options.min_dem_coverage * n * n || heights.empty()) {
    throw BadInput(dem.path(), "covers " + std::to_string(heights.size()) + " of " +
                                   std::to_string(n * n) + " points under the render (centre " +
                                   FormatFixed(center_ll.lat, 6) + ", " +
                                   FormatFixed(center_ll.lon, 6) + "): not the flight's area");
  }
  std::sort(heights.begin(), heights.end());
  auto Percentile = [&](double q) {
    return heights[static_cast<size_t>(std::lround(q * static_cast<double>(heights.size() - 1)))];
  };
  out->ground_height_m = Percentile(0.5);
  out->dem_height_p10_m = Percentile(0.1);
  out->dem_height_p90_m = Percentile(0.9);
  out->dem_samples = static_cast<int>(heights.size());
  out->dem_path = dem.path();
  out->vertical_reference = "dem";
  out->vertical_datum = "WGS84 ellipsoid, from DEM heights in " + dem.vertical_datum();
  if (dem.assumed_datum()) {
    out->warnings.push_back("the DEM names no vertical datum: its heights were taken as EGM96 (" +
                            dem.vertical_datum() + "); say otherwise with --dem-vertical");
  }
  if (out->dem_height_p90_m - out->dem_height_p10_m > 5) {
    out->warnings.push_back(
        "the ground under the render spans " +
        FormatFixed(out->dem_height_p90_m - out->dem_height_p10_m, 1) +
        " m (DEM, 10th-90th percentile); the levelled ground is put at the median");
  }
}

// 3b. The ground from the photos' GPS heights.
void GpsVerticalReference(const GeorefInputs& in, const Eigen::Vector2d& center_leveled,
                          GeorefResult* out) {
  const GpsPrior& g = *in.gps_prior;
  Eigen::Vector3d enu =
      g.enu_from_leveled * Eigen::Vector3d(center_leveled.x(), center_leveled.y(), 0);
  if (g.camera_mean_leveled && g.camera_mean_enu && in.nadir.gsd > 0 && in.registration.scale > 0) {
    // The cameras' mean GPS height less their mean height above the
    // levelled ground, in metres through the registration's scale (the
    // prior's own scale and tilt come from noisy GPS and move this by metres).
    const double metres_per_unit =
        out->satellite_ground_gsd_m * in.registration.scale / in.nadir.gsd;
    enu.z() = g.camera_mean_enu->z() - metres_per_unit * g.camera_mean_leveled->z();
  }
  out->ground_height_m = LocalEnu(g.origin_lat, g.origin_lon, g.origin_h).Wgs84FromEnu(enu).z();
  out->vertical_reference = "gps";
  out->vertical_datum = g.height_datum.empty() ? "GPS altitude" : g.height_datum;
  out->warnings.push_back("heights from the photos' GPS altitude (" + out->vertical_datum +
                          "), not a surveyed ellipsoidal height");
}

// 2-3. The origin (the render centre, on the ground) and the vertical
// reference: given ground height > DEM > GPS heights > 0 with a warning.
void OriginAndVerticalReference(const RenderChain& chain, const GeorefOptions& options,
                                GeorefResult* out) {
  const Eigen::Vector2d center_px = chain.CenterPixel();
  const LatLon center_ll = chain.LatLonOfRenderPixel(center_px);
  out->origin_lat = center_ll.lat;
  out->origin_lon = center_ll.lon;
  out->satellite_ground_gsd_m = chain.satellite.GroundGsdAt(chain.SatellitePixel(center_px));
  if (options.ground_height_m) {
    out->vertical_reference = "ground_height";
    out->ground_height_m = *options.ground_height_m;
  } else if (chain.in.dem) {
    DemVerticalReference(chain, center_ll, options, out);
  } else if (chain.in.gps_prior) {
    GpsVerticalReference(chain.in, Apply(chain.leveled_from_pixel, center_px), out);
  } else {
    out->vertical_reference = "none";
    out->ground_height_m = 0;
    out->warnings.push_back(
        "no vertical reference (no ground height, no GPS): the ground is put at 0 m above the "
        "WGS84 ellipsoid; heights are relative to the ground");
  }
  out->origin_h = out->ground_height_m;
}

// RMS of a 2D similarity's residuals over point pairs.
double FitRms(const Sim2& b_from_a, const std::vector<Eigen::Vector2d>& a,
              const std::vector<Eigen::Vector2d>& b) {
  double sq = 0;
  for (size_t i = 0; i < a.size(); ++i) sq += (b_from_a * a[i] - b[i]).squaredNorm();
  return std::sqrt(sq / a.size());
}

// 4. The exact chain on the grid, fitted by a 2D similarity and lifted to
// enu_from_leveled. Returns the grid's leveled XY.
std::vector<Eigen::Vector2d> FitEnuFromLeveled(const RenderChain& chain,
                                               const GeorefOptions& options, GeorefResult* out,
                                               Sim2* enu_from_leveled_2d) {
  const LocalEnu enu(out->origin_lat, out->origin_lon, out->origin_h);
  std::vector<Eigen::Vector2d> leveled_xy, enu_xy;
  for (int a = 0; a < chain.n; ++a) {
    for (int b = 0; b < chain.n; ++b) {
      const Eigen::Vector2d px = chain.GridPixel(a, b);
      const LatLon ll = chain.LatLonOfRenderPixel(px);
      const Eigen::Vector3d e = enu.EnuFromWgs84(ll.lat, ll.lon, out->origin_h);
      leveled_xy.push_back(Apply(chain.leveled_from_pixel, px));
      enu_xy.push_back(e.head<2>());
    }
  }
  const std::optional<Sim2> fit = EstimateSim2Umeyama(leveled_xy, enu_xy);
  if (!fit) throw std::invalid_argument("degenerate render/registration geometry");
  double extent = 0;
  for (const Eigen::Vector2d& e : enu_xy) extent = std::max(extent, e.norm());
  out->enu_fit_residual_m = FitRms(*fit, leveled_xy, enu_xy);
  if (out->enu_fit_residual_m > 0.1 * extent) {
    // A mirrored chain (e.g. a registration with the wrong handedness) cannot be a similarity.
    throw std::invalid_argument("registration and render do not compose to a similarity (RMS " +
                                FormatFixed(out->enu_fit_residual_m, 2) + " m over " +
                                FormatFixed(extent, 1) + " m): mirrored or inconsistent files");
  }
  if (out->enu_fit_residual_m > options.max_fit_residual_m) {
    out->warnings.push_back(
        "the satellite's projection departs from a similarity over the render by " +
        FormatFixed(out->enu_fit_residual_m, 3) + " m RMS");
  }
  const Sim2& s2 = *fit;
  out->enu_from_leveled = Sim3FromSim2AboutZ(s2);
  out->enu_from_model = out->enu_from_leveled * chain.in.leveled_from_model;
  out->scale_m_per_unit = s2.scale;
  out->ground_gsd_m = s2.scale * chain.in.nadir.gsd;
  // Leveled +Y in ENU is (-sin, cos): bearing = atan2(east, north).
  out->render_yaw_deg =
      WrapDegrees360(DegFromRad(std::atan2(-std::sin(s2.angle_rad), std::cos(s2.angle_rad))));
  if (chain.in.gps_prior) {
    const double ratio = chain.in.gps_prior->enu_from_leveled.scale / s2.scale;
    if (ratio < 0.8 || ratio > 1.25) {
      out->warnings.push_back("the GPS prior's scale differs from the registration's by a factor " +
                              FormatFixed(ratio, 3));
    }
  }
  *enu_from_leveled_2d = s2;
  return leveled_xy;
}

// 4b. The DEM as a gravity cue: the model's points on the map against the
// DEM's heights; the weighed tilt taken out (a rotation of the leveled frame
// about the render's centre on the ground, where the registration pins the
// model) of enu_from_leveled and, through `corrected_leveled_from_model`,
// of crs_from_model.
void DemTiltCorrection(const GeorefInputs& in, const GeorefOptions& options,
                       const Sim2& enu_from_leveled_2d, GeorefResult* out,
                       Sim3* corrected_leveled_from_model) {
  if (!in.dem || in.points_leveled.empty() || options.ground_height_m) {
    out->dem_tilt.reason = !in.dem                     ? "no DEM"
                           : in.points_leveled.empty() ? "no model points"
                                                       : "a ground height was given";
    return;
  }
  const LocalEnu enu(out->origin_lat, out->origin_lon, out->origin_h);
  const size_t step = std::max<size_t>(
      1, in.points_leveled.size() / static_cast<size_t>(std::max(1, options.dem_tilt.max_points)));
  std::vector<GroundHeightDifference> d;
  d.reserve(in.points_leveled.size() / step + 1);
  for (size_t i = 0; i < in.points_leveled.size(); i += step) {
    const Eigen::Vector3d e = out->enu_from_leveled * in.points_leveled[i];
    const Eigen::Vector3d llh = enu.Wgs84FromEnu(e);
    const std::optional<double> h = in.dem->EllipsoidalHeightAt(llh.x(), llh.y());
    if (!h) continue;
    d.push_back({e.head<2>(), llh.z() - *h});
  }
  out->dem_tilt = FitDemTilt(d, in.tilt_sigma_deg, options.dem_tilt);
  if (out->dem_tilt.status != "ok") return;
  // The slope along ENU, carried into leveled x, y: enu = s R(theta) leveled.
  const Eigen::Rotation2Dd r(enu_from_leveled_2d.angle_rad);
  const Eigen::Vector2d slope_leveled =
      r.toRotationMatrix().transpose() * (out->dem_tilt.weight * out->dem_tilt.slope_en);
  // leveled_from_model stays level.json's (the frame of model_leveled/ and
  // nadir.json, which every reader of the workspace maps through it); the
  // correction goes into the maps out of that frame.
  const Sim3 correction = LeveledCorrectionFor(slope_leveled, in.nadir.center);
  out->enu_from_leveled = out->enu_from_leveled * correction;
  out->enu_from_model = out->enu_from_leveled * in.leveled_from_model;
  *corrected_leveled_from_model = correction * in.leveled_from_model;
  if (out->dem_tilt.disagrees) {
    out->warnings.push_back("the model's ground leans " + FormatFixed(out->dem_tilt.tilt_deg, 2) +
                            " deg against the DEM, beyond three sigma of the levelling (" +
                            FormatFixed(in.tilt_sigma_deg.value_or(2.5), 2) +
                            " deg) and the DEM cue (" + FormatFixed(out->dem_tilt.sigma_deg, 2) +
                            " deg): check the DEM and its vertical datum");
  }
}

// 5. Output CRS and crs_from_model (a Sim3 fitted to the exact map over the model's volume).
// Horizontal: a 2D similarity fitted to the exact map of the ground grid.
// Vertical: crs z is the ellipsoidal height, z = h0 + s_crs * z_leveled (a
// Sim3 has one scale, so heights carry the projection's point scale k =
// s_crs / s_enu; ~0.9996 for UTM. Exact heights: Wgs84FromModel, ExactCrsFromModel).
void FitCrsFromModel(const std::vector<Eigen::Vector2d>& leveled_xy,
                     const Sim2& enu_from_leveled_2d, const Sim3& leveled_from_model,
                     const GeorefOptions& options, GeorefResult* out) {
  out->epsg = options.output_epsg ? options.output_epsg
                                  : UtmZoneFor(out->origin_lat, out->origin_lon).Epsg();
  const CrsTransform crs(out->epsg);
  if (crs.IsGeographic()) {
    throw UsageError("EPSG:" + std::to_string(out->epsg) +
                     " is geographic; crs_from_model needs a projected CRS in metres (latitude/"
                     "longitude outputs are always WGS84)");
  }
  out->crs_name = crs.Name();
  const Eigen::Vector2d origin_crs = crs.CrsFromWgs84(out->origin_lat, out->origin_lon);
  out->crs_offset = Eigen::Vector3d(std::round(origin_crs.x()), std::round(origin_crs.y()),
                                    std::round(out->origin_h));
  const LocalEnu enu(out->origin_lat, out->origin_lon, out->origin_h);
  std::vector<Eigen::Vector2d> crs_local_xy;
  for (const Eigen::Vector2d& xy : leveled_xy) {
    const Eigen::Vector3d llh =
        enu.Wgs84FromEnu(out->enu_from_leveled * Eigen::Vector3d(xy.x(), xy.y(), 0));
    crs_local_xy.push_back(crs.CrsFromWgs84(llh.x(), llh.y()) - out->crs_offset.head<2>());
  }
  const std::optional<Sim2> fit = EstimateSim2Umeyama(leveled_xy, crs_local_xy);
  if (!fit) throw std::invalid_argument("degenerate output-CRS fit");
  out->crs_fit_residual_m = FitRms(*fit, leveled_xy, crs_local_xy);
  if (out->crs_fit_residual_m > options.max_fit_residual_m) {
    out->warnings.push_back("EPSG:" + std::to_string(out->epsg) +
                            " departs from a similarity over the render by " +
                            FormatFixed(out->crs_fit_residual_m, 3) +
                            " m RMS; latitude/longitude outputs and model_geo.ply are exact, "
                            "crs_from_model is not");
  }
  const Sim2& c2 = *fit;
  const double k = c2.scale / enu_from_leveled_2d.scale;
  if (std::abs(k - 1.0) > 0.01) {
    out->warnings.push_back("EPSG:" + std::to_string(out->epsg) + " has a point scale of " +
                            FormatFixed(k, 4) +
                            " here (not ground metres): crs_from_model scales heights by it too; "
                            "cameras.csv and model_geo.ply heights are exact");
  }
  const Sim2 crs_from_leveled_2d(c2.scale, c2.angle_rad,
                                 c2.translation + out->crs_offset.head<2>());
  const Sim3 crs_from_leveled = Sim3FromSim2AboutZ(crs_from_leveled_2d, out->origin_h);
  out->crs_from_model = crs_from_leveled * leveled_from_model;
}

// 6. The registration summary of georef.json.
Json RegistrationSummaryJson(const RegistrationSummary& reg, const GeoRaster& satellite,
                             double satellite_ground_gsd_m) {
  Json r;
  r["status"] = reg.status;
  r["satellite_from_query"] = JsonFromMatrix(reg.satellite_from_query);
  r["scale"] = reg.scale;
  r["rotation_deg"] = reg.rotation_deg;
  r["num_matches"] = reg.num_matches;
  r["num_inliers"] = reg.num_inliers;
  r["inlier_ratio"] = reg.inlier_ratio;
  r["confidence"] = reg.confidence;
  r["residual_px"] = reg.residual_px;
  r["residual_m"] = reg.residual_px * satellite_ground_gsd_m;
  r["satellite"] = satellite.path();
  r["satellite_epsg"] = satellite.Epsg();
  r["satellite_ground_gsd_m"] = satellite_ground_gsd_m;
  return r;
}

// 7b. The cameras' spread over the ground (reconstruct/distortion.h): the
// lens profile's sigma as the prior of the spread's error, and up to two
// measurements of it, weighed by inverse variance: with GPS, the GPS fit's
// scale against the registration's (the GPS fits the cameras, the
// registration the ground); with a DEM, the dome of the model's ground
// against it (the k1 error that bends the ground bends the spread with it:
// spread_per_k1 / dome_per_k1 per unit of dome). The weighed error is taken
// out of the cameras (GeolocateCameras) about the cameras' centre.
void CameraSpread(const GeorefInputs& in, const GeorefResult& out, GeorefUncertainty* u) {
  u->camera_spread_center_leveled = u->center_leveled;
  if (in.cameras_mean_leveled) u->camera_spread_center_leveled = *in.cameras_mean_leveled;
  if (!in.camera_spread_sigma_rel) return;
  const double prior = *in.camera_spread_sigma_rel;
  u->camera_spread_prior_sigma_rel = prior;
  u->camera_spread_sigma_rel = prior;
  if (!(prior > 0) || !(out.scale_m_per_unit > 0)) return;
  double weight = 1.0 / (prior * prior), weighted = 0.0;
  const GpsPrior* gps = in.gps_prior ? &*in.gps_prior : nullptr;
  if (gps && gps->scale_sigma_rel > 0 && gps->enu_from_leveled.scale > 0) {
    // The model's cameras spread by (1 + d) over its ground: the GPS fit's
    // scale is the ground's over (1 + d). The measurement's sigma is the GPS
    // fit's and the registration's scale sigmas (u->scale_sigma_rel, set
    // before this) in quadrature.
    const double measured = out.scale_m_per_unit / gps->enu_from_leveled.scale - 1.0;
    const double sigma = std::hypot(gps->scale_sigma_rel, u->scale_sigma_rel);
    u->camera_spread_gps_rel = measured;
    weight += 1.0 / (sigma * sigma);
    weighted += measured / (sigma * sigma);
    if (gps->camera_mean_leveled)
      u->camera_spread_center_leveled = gps->camera_mean_leveled->head<2>();
  }
  const DemTiltReport& dem = out.dem_tilt;
  const double m_per_model_unit = out.enu_from_model.scale;
  if (dem.status == "ok" && dem.dome_sigma_per_m > 0 && std::abs(in.dome_per_k1) > 0 &&
      in.spread_per_k1 != 0 && m_per_model_unit > 0) {
    // The dome in 1 / model unit, over its change per k1: the k1 error.
    const double per_dome = in.spread_per_k1 / in.dome_per_k1;
    const double measured = per_dome * dem.dome_per_m * m_per_model_unit;
    const double sigma = std::abs(per_dome) * dem.dome_sigma_per_m * m_per_model_unit;
    if (std::isfinite(measured) && sigma > 0 && std::isfinite(sigma)) {
      u->camera_spread_dem_rel = measured;
      u->camera_spread_dem_sigma_rel = sigma;
      weight += 1.0 / (sigma * sigma);
      weighted += measured / (sigma * sigma);
    }
  }
  const NadirSpreadReport& nadir = out.nadir_spread;
  if (nadir.status == "ok" && nadir.spread_sigma_rel > 0) {
    const double sigma = nadir.spread_sigma_rel;
    u->camera_spread_nadir_rel = nadir.spread_rel;
    u->camera_spread_nadir_sigma_rel = sigma;
    weight += 1.0 / (sigma * sigma);
    weighted += nadir.spread_rel / (sigma * sigma);
  }
  u->camera_spread_correction_rel = weighted / weight;
  u->camera_spread_sigma_rel = 1.0 / std::sqrt(weight);
}

// 6b. The photos' leans as a measurement of the cameras' spread, over the
// ground at the model points' median height (the leveled Z = 0 without them).
NadirSpreadReport SpreadFromLeans(const GeorefInputs& in, const GeorefOptions& options) {
  if (in.cameras_leveled.empty()) {
    NadirSpreadReport r;
    r.reason = "no cameras given";
    return r;
  }
  double ground = 0.0;
  if (!in.points_leveled.empty()) {
    const size_t step = std::max<size_t>(1, in.points_leveled.size() / 20000);
    std::vector<double> z;
    z.reserve(in.points_leveled.size() / step + 1);
    for (size_t i = 0; i < in.points_leveled.size(); i += step)
      z.push_back(in.points_leveled[i].z());
    std::nth_element(z.begin(), z.begin() + static_cast<std::ptrdiff_t>(z.size() / 2), z.end());
    ground = z[z.size() / 2];
  }
  return MeasureSpreadFromLeans(in.cameras_leveled, ground, options.nadir_spread);
}

// 7. The error budget. Without the refinement's covariance in REG.json, the
// registration's sigmas follow from its inliers: n matches with residual
// RMS r pin the centre to r / sqrt(n), and the scale and rotation to
// r / (sqrt(n) R) with R the RMS distance of the matches from the centre
// (taken as that of points spread evenly over the footprint).
GeorefUncertainty ComputeUncertainty(const GeorefInputs& in, const GeorefResult& out,
                                     const GeorefOptions& options) {
  GeorefUncertainty u;
  const RegistrationSummary& reg = in.registration;
  const double n = std::max(1, reg.num_inliers);
  const double diagonal_px = reg.scale * std::hypot(in.nadir.width, in.nadir.height);
  const double spread_px = std::max(1.0, diagonal_px / std::sqrt(12.0));
  const double fallback_px = reg.residual_px / std::sqrt(n);
  u.registration_method = !reg.center_sigma_px             ? "inlier_residuals"
                          : reg.uncertainty_method.empty() ? "covariance"
                                                           : reg.uncertainty_method;
  // REG.json's center_sigma_px is per axis; the budget is radial (x sqrt 2).
  const double center_px =
      reg.center_sigma_px ? *reg.center_sigma_px * std::sqrt(2.0) : fallback_px;
  u.registration_floor_m = options.registration_floor_px * out.satellite_ground_gsd_m;
  u.registration_sigma_m =
      std::hypot(center_px * out.satellite_ground_gsd_m, u.registration_floor_m);
  // The floor bounds the scale and the rotation too: the floor's error at the
  // footprint's RMS radius. A small footprint's covariance claimed 0.1-0.2%
  // where its ground scale was 0.2-2.2% off (docs/benchmarks.md).
  const double floor_rel = options.registration_floor_px / spread_px;
  u.scale_sigma_rel = std::hypot(reg.scale_sigma_rel.value_or(fallback_px / spread_px), floor_rel);
  u.rotation_sigma_deg = std::hypot(
      reg.rotation_sigma_deg.value_or(DegFromRad(fallback_px / spread_px)), DegFromRad(floor_rel));
  u.tilt_known = in.tilt_sigma_deg.has_value();
  u.tilt_sigma_deg = in.tilt_sigma_deg.value_or(0.0);
  u.tilt_source = u.tilt_known ? in.tilt_source : "unknown";
  if (out.dem_tilt.status == "ok") {
    u.tilt_known = true;
    u.tilt_sigma_deg = out.dem_tilt.combined_sigma_deg;
    u.tilt_source = (in.tilt_source.empty() ? "" : in.tilt_source + "+") + "dem";
  }
  u.center_leveled = in.nadir.center;
  CameraSpread(in, out, &u);
  return u;
}

// A measurement of the cameras' spread further than 3 x `test_sigma` from
// the lens profile's prior (zero): a warning saying what measured it, its
// sigma and the prior's, and what may be wrong.
void WarnOnSpread(double measured, double test_sigma, double prior_sigma, double own_sigma,
                  const std::string& subject, const std::string& whose, const std::string& cause,
                  std::vector<std::string>* warnings) {
  if (!(std::abs(measured) > 3.0 * test_sigma)) return;
  warnings->push_back(subject + " the cameras' spread " + FormatFixed(100.0 * measured, 2) +
                      "% off the ground's, beyond the lens profile's " +
                      FormatFixed(100.0 * prior_sigma, 2) + "% and " + whose + " own " +
                      FormatFixed(100.0 * own_sigma, 2) + "% (1 sigma): " + cause +
                      ", or a model bent by its lens");
}

}  // namespace

GeorefResult ComputeGeoref(const GeorefInputs& in, const GeoRaster& satellite,
                           const GeorefOptions& options) {
  CheckGeorefInputs(in, options);  // 1
  GeorefResult out;
  out.leveled_from_model = in.leveled_from_model;
  const RenderChain chain{in, satellite, options.grid_samples};
  OriginAndVerticalReference(chain, options, &out);  // 2, 3
  Sim2 enu_from_leveled_2d;
  const std::vector<Eigen::Vector2d> leveled_xy =
      FitEnuFromLeveled(chain, options, &out, &enu_from_leveled_2d);  // 4
  Sim3 corrected_leveled_from_model = in.leveled_from_model;
  DemTiltCorrection(in, options, enu_from_leveled_2d, &out, &corrected_leveled_from_model);  // 4b
  FitCrsFromModel(leveled_xy, enu_from_leveled_2d, corrected_leveled_from_model, options,
                  &out);  // 5
  out.registration =
      RegistrationSummaryJson(in.registration, satellite, out.satellite_ground_gsd_m);
  out.nadir_spread = SpreadFromLeans(in, options);         // 6b
  out.uncertainty = ComputeUncertainty(in, out, options);  // 7
  const GeorefUncertainty& u = out.uncertainty;
  const double prior = u.camera_spread_prior_sigma_rel;
  if (u.camera_spread_gps_rel && in.gps_prior) {
    const double own = in.gps_prior->scale_sigma_rel;
    WarnOnSpread(*u.camera_spread_gps_rel, std::hypot(prior, own, u.scale_sigma_rel), prior, own,
                 "the GPS puts", "its", "bad GPS", &out.warnings);
  }
  if (u.camera_spread_dem_rel) {
    const double own = u.camera_spread_dem_sigma_rel;
    WarnOnSpread(*u.camera_spread_dem_rel, std::hypot(prior, own), prior, own,
                 "the DEM's dome puts", "its", "a DEM that does not fit the ground", &out.warnings);
  }
  if (u.camera_spread_nadir_rel) {
    const double own = u.camera_spread_nadir_sigma_rel;
    WarnOnSpread(*u.camera_spread_nadir_rel, std::hypot(prior, own), prior, own,
                 "the photos' leans put", "their", "photos not taken pointing down", &out.warnings);
  }
  if (!out.uncertainty.tilt_known) {
    out.warnings.push_back(
        "level.json does not say how far its up may be from gravity (written before error bars; "
        "rerun reconstruct): the cameras' sigma_m leaves the levelling's tilt out");
  }
  for (const std::string& w : out.warnings) LogWarning("georef: " + w);
  return out;
}

Json GeorefJsonFromResult(const GeorefResult& g) {
  Json j;
  Json crs = JsonFromSim3(g.crs_from_model);
  crs["epsg"] = g.epsg;
  j["crs_from_model"] = std::move(crs);
  j["epsg"] = g.epsg;
  j["crs_name"] = g.crs_name;
  j["origin"] = {{"lat", g.origin_lat},
                 {"lon", g.origin_lon},
                 {"h", g.origin_h},
                 {"frame", "enu (East-North-Up metres at this WGS84 point)"}};
  j["enu_from_model"] = JsonFromSim3(g.enu_from_model);
  j["enu_from_leveled"] = JsonFromSim3(g.enu_from_leveled);
  j["leveled_from_model"] = JsonFromMatrix(g.leveled_from_model.ToMatrix4());
  j["vertical_reference"] = {{"source", g.vertical_reference},
                             {"ground_height_m", g.ground_height_m},
                             {"datum", g.vertical_datum}};
  if (g.vertical_reference == "dem") {
    j["vertical_reference"]["dem"] = {{"path", g.dem_path},
                                      {"samples", g.dem_samples},
                                      {"height_p10_m", g.dem_height_p10_m},
                                      {"height_p90_m", g.dem_height_p90_m},
                                      {"tilt", JsonFromDemTiltReport(g.dem_tilt)}};
  }
  j["model_geo_offset"] = {g.crs_offset.x(), g.crs_offset.y(), g.crs_offset.z()};
  j["scale_m_per_unit"] = g.scale_m_per_unit;
  j["ground_gsd_m"] = g.ground_gsd_m;
  j["render_yaw_deg"] = g.render_yaw_deg;
  j["satellite_ground_gsd_m"] = g.satellite_ground_gsd_m;
  j["enu_fit_residual_m"] = g.enu_fit_residual_m;
  j["crs_fit_residual_m"] = g.crs_fit_residual_m;
  j["registration"] = g.registration.is_null() ? Json::object() : g.registration;
  const GeorefUncertainty& u = g.uncertainty;
  j["uncertainty"] = {
      {"registration_sigma_m", u.registration_sigma_m},
      {"registration_floor_m", u.registration_floor_m},
      {"registration_method", u.registration_method},
      {"scale_sigma_rel", u.scale_sigma_rel},
      {"rotation_sigma_deg", u.rotation_sigma_deg},
      {"tilt_sigma_deg", u.tilt_known ? Json(u.tilt_sigma_deg) : Json()},
      {"tilt_source", u.tilt_source},
      {"camera_spread_sigma_rel", u.camera_spread_sigma_rel},
      {"camera_spread_prior_sigma_rel", u.camera_spread_prior_sigma_rel},
      {"camera_spread_gps_rel", u.camera_spread_gps_rel ? Json(*u.camera_spread_gps_rel) : Json()},
      {"camera_spread_dem_rel", u.camera_spread_dem_rel ? Json(*u.camera_spread_dem_rel) : Json()},
      {"camera_spread_dem_sigma_rel", u.camera_spread_dem_sigma_rel},
      {"camera_spread_nadir_rel",
       u.camera_spread_nadir_rel ? Json(*u.camera_spread_nadir_rel) : Json()},
      {"camera_spread_nadir_sigma_rel", u.camera_spread_nadir_sigma_rel},
      {"camera_spread_nadir", JsonFromNadirSpreadReport(g.nadir_spread)},
      {"camera_spread_correction_rel", u.camera_spread_correction_rel},
      {"camera_spread_center_leveled",
       {u.camera_spread_center_leveled.x(), u.camera_spread_center_leveled.y()}},
      {"center_leveled", {u.center_leveled.x(), u.center_leveled.y()}}};
  j["warnings"] = g.warnings;
  return j;
}

GeorefResult GeorefResultFromJson(const Json& j) {
  GeorefResult g;
  g.crs_from_model = Sim3FromJson(RequireField(j, "crs_from_model"), "crs_from_model");
  g.epsg = static_cast<int>(NumberField(j, "epsg"));
  if (j.contains("crs_name") && j["crs_name"].is_string())
    g.crs_name = j["crs_name"].get<std::string>();
  const Json& o = RequireField(j, "origin");
  g.origin_lat = NumberField(o, "lat");
  g.origin_lon = NumberField(o, "lon");
  g.origin_h = NumberField(o, "h");
  g.enu_from_model = Sim3FromJson(RequireField(j, "enu_from_model"), "enu_from_model");
  if (j.contains("enu_from_leveled")) {
    g.enu_from_leveled = Sim3FromJson(j["enu_from_leveled"], "enu_from_leveled");
  }
  if (j.contains("leveled_from_model")) {
    const Eigen::MatrixXd m = MatrixFromJson(j["leveled_from_model"], 4, 4, "leveled_from_model");
    g.leveled_from_model = Sim3::FromMatrix(m.topRows<3>());
  }
  if (j.contains("vertical_reference") && j["vertical_reference"].is_object()) {
    const Json& v = j["vertical_reference"];
    if (v.contains("source") && v["source"].is_string())
      g.vertical_reference = v["source"].get<std::string>();
    if (v.contains("datum") && v["datum"].is_string())
      g.vertical_datum = v["datum"].get<std::string>();
    g.ground_height_m = OptionalNumber(v, "ground_height_m", g.origin_h);
    if (v.contains("dem") && v["dem"].is_object()) {
      const Json& d = v["dem"];
      if (d.contains("path") && d["path"].is_string()) g.dem_path = d["path"].get<std::string>();
      g.dem_samples = static_cast<int>(OptionalNumber(d, "samples", 0));
      g.dem_height_p10_m = OptionalNumber(d, "height_p10_m", 0);
      g.dem_height_p90_m = OptionalNumber(d, "height_p90_m", 0);
    }
  }
  if (j.contains("model_geo_offset")) {
    g.crs_offset = Vector3FromJson(j["model_geo_offset"], "model_geo_offset");
  }
  g.scale_m_per_unit = OptionalNumber(j, "scale_m_per_unit", g.enu_from_model.scale);
  g.ground_gsd_m = OptionalNumber(j, "ground_gsd_m", 0);
  g.render_yaw_deg = OptionalNumber(j, "render_yaw_deg", 0);
  g.satellite_ground_gsd_m = OptionalNumber(j, "satellite_ground_gsd_m", 0);
  g.enu_fit_residual_m = OptionalNumber(j, "enu_fit_residual_m", 0);
  g.crs_fit_residual_m = OptionalNumber(j, "crs_fit_residual_m", 0);
  if (j.contains("registration")) g.registration = j["registration"];
  if (j.contains("uncertainty") && j["uncertainty"].is_object()) {
    const Json& u = j["uncertainty"];
    GeorefUncertainty& gu = g.uncertainty;
    gu.registration_sigma_m = OptionalNumber(u, "registration_sigma_m", 0);
    gu.registration_floor_m = OptionalNumber(u, "registration_floor_m", 0);
    gu.scale_sigma_rel = OptionalNumber(u, "scale_sigma_rel", 0);
    gu.rotation_sigma_deg = OptionalNumber(u, "rotation_sigma_deg", 0);
    gu.camera_spread_sigma_rel = OptionalNumber(u, "camera_spread_sigma_rel", 0);
    gu.camera_spread_prior_sigma_rel = OptionalNumber(u, "camera_spread_prior_sigma_rel", 0);
    gu.camera_spread_correction_rel = OptionalNumber(u, "camera_spread_correction_rel", 0);
    if (u.contains("camera_spread_gps_rel") && u["camera_spread_gps_rel"].is_number()) {
      gu.camera_spread_gps_rel = u["camera_spread_gps_rel"].get<double>();
    }
    if (u.contains("camera_spread_dem_rel") && u["camera_spread_dem_rel"].is_number()) {
      gu.camera_spread_dem_rel = u["camera_spread_dem_rel"].get<double>();
    }
    gu.camera_spread_dem_sigma_rel = OptionalNumber(u, "camera_spread_dem_sigma_rel", 0);
    if (u.contains("camera_spread_nadir_rel") && u["camera_spread_nadir_rel"].is_number()) {
      gu.camera_spread_nadir_rel = u["camera_spread_nadir_rel"].get<double>();
    }
    gu.camera_spread_nadir_sigma_rel = OptionalNumber(u, "camera_spread_nadir_sigma_rel", 0);
    if (u.contains("camera_spread_nadir") && u["camera_spread_nadir"].is_object()) {
      g.nadir_spread = NadirSpreadReportFromJson(u["camera_spread_nadir"]);
    }
    gu.tilt_known = u.contains("tilt_sigma_deg") && u["tilt_sigma_deg"].is_number();
    gu.tilt_sigma_deg = OptionalNumber(u, "tilt_sigma_deg", 0);
    if (u.contains("tilt_source") && u["tilt_source"].is_string())
      gu.tilt_source = u["tilt_source"].get<std::string>();
    if (u.contains("registration_method") && u["registration_method"].is_string())
      gu.registration_method = u["registration_method"].get<std::string>();
    auto xy = [&](const char* key, Eigen::Vector2d* v) {
      if (u.contains(key) && u[key].is_array() && u[key].size() == 2) {
        *v = Eigen::Vector2d(u[key][0].get<double>(), u[key][1].get<double>());
      }
    };
    xy("center_leveled", &gu.center_leveled);
    gu.camera_spread_center_leveled = gu.center_leveled;
    xy("camera_spread_center_leveled", &gu.camera_spread_center_leveled);
  }
  if (j.contains("warnings") && j["warnings"].is_array()) {
    for (const Json& w : j["warnings"]) {
      if (w.is_string()) g.warnings.push_back(w.get<std::string>());
    }
  }
  return g;
}

std::vector<Eigen::Vector3d> ExactCrsFromModel(const GeorefResult& georef,
                                               const std::vector<Eigen::Vector3d>& model_points) {
  const LocalEnu enu = georef.Enu();
  std::vector<Eigen::Vector3d> lat_lon_h;
  lat_lon_h.reserve(model_points.size());
  for (const Eigen::Vector3d& p : model_points)
    lat_lon_h.push_back(enu.Wgs84FromEnu(georef.enu_from_model * p));
  return CrsTransform(georef.epsg).CrsFromWgs84(lat_lon_h);
}

void WriteGeorefJson(const std::string& path, const GeorefResult& result, const Json& options) {
  Json j = GeorefJsonFromResult(result);
  if (!options.is_null()) j["options"] = options;
  WriteJsonFileAtomic(path, j);
}

GeorefResult ReadGeorefJson(const std::string& path) {
  const Json j = ReadJsonFile(path);
  return NamingFile(path, [&] { return GeorefResultFromJson(j); });
}

}  // namespace geoalign
