#include "locate/pose.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "core/transforms.h"
#include "georef/geodesy.h"

namespace geoalign {

double BearingDeg(const LatLon& from, const LatLon& to) {
  const LocalEnu enu(from.lat, from.lon, 0.0);
  const Eigen::Vector3d p = enu.EnuFromWgs84(to.lat, to.lon, 0.0);
  return WrapDegrees360(DegFromRad(std::atan2(p.x(), p.y())));
}

double DistanceM(const LatLon& a, const LatLon& b) {
  const LocalEnu enu(a.lat, a.lon, 0.0);
  return enu.EnuFromWgs84(b.lat, b.lon, 0.0).head<2>().norm();
}

double RegistrationSigmaM(const RegistrationReport& reg, double satellite_gsd_m, std::string* how) {
  if (reg.uncertainty.valid && reg.uncertainty.center_sigma_px > 0) {
    if (how) *how = "registration uncertainty.center_sigma_px (" + reg.uncertainty.method + ")";
    return reg.uncertainty.center_sigma_px * satellite_gsd_m;
  }
  if (how) *how = "registration residual_px / sqrt(num_inliers)";
  return reg.residual_px / std::sqrt(std::max(1, reg.num_inliers)) * satellite_gsd_m;
}

namespace {

// The ellipsoidal height of the ground under the fix, when something says it.
std::optional<double> GroundHeightAt(const LatLon& ll, const DemRaster* dem,
                                     const LocateOptions& options, const LocatedPhoto& photo) {
  if (dem) return dem->EllipsoidalHeightAt(ll.lat, ll.lon);
  if (options.ground_height_m) return options.ground_height_m;
  if (photo.height_source == "xmp relative altitude" && photo.gps_altitude_m && photo.height_hint_m)
    return *photo.gps_altitude_m - *photo.height_hint_m;
  return std::nullopt;
}

}  // namespace

void SolveFixOnGround(const StabilisedView& view, const GeoRaster& satellite, const DemRaster* dem,
                      const LocateOptions& options, LocatedPhoto* out) {
  const RegistrationReport& reg = out->registration;
  const Sim2& satellite_from_view = reg.satellite_from_query;
  out->satellite_px = satellite_from_view * view.principal_px;
  const LatLon fix = satellite.Wgs84FromPixel(out->satellite_px);
  const double sat_gsd = satellite.GroundGsdAt(out->satellite_px);
  out->satellite_gsd_m = sat_gsd;
  out->lat = fix.lat;
  out->lon = fix.lon;

  // Height above the ground from the registered scale.
  const double height = reg.scale * sat_gsd * view.focal_px;
  out->height_above_ground_m = height;
  out->ground_height_m = GroundHeightAt(fix, dem, options, *out);
  if (out->ground_height_m) {
    out->alt_m = *out->ground_height_m + height;
  } else if (out->gps_altitude_m) {
    out->alt_m = out->gps_altitude_m;  // no ground reference: the photo's own GPS height
  }

  // Yaw: the view's up direction (100 view pixels up) on the ground.
  const Eigen::Vector2d up_px =
      satellite_from_view * (view.principal_px + Eigen::Vector2d(0.0, -100.0));
  out->yaw_deg = BearingDeg(fix, satellite.Wgs84FromPixel(up_px));
  out->pitch_deg = out->tilt_deg - 90.0;
  out->roll_deg = out->input_roll_deg;

  // 1-sigma horizontal error.
  std::string reg_how;
  const double reg_sigma_m = RegistrationSigmaM(reg, sat_gsd, &reg_how);
  const double attitude_sigma_deg = out->attitude_source == "assumed nadir"
                                        ? options.assumed_attitude_sigma_deg
                                        : options.attitude_sigma_deg;
  const double attitude_sigma_m = height * std::tan(RadFromDeg(attitude_sigma_deg));
  const double raster_sigma_m = options.satellite_sigma_px * sat_gsd;
  out->sigma_m = std::sqrt(reg_sigma_m * reg_sigma_m + attitude_sigma_m * attitude_sigma_m +
                           raster_sigma_m * raster_sigma_m);
  out->sigma_source = reg_how + " x satellite gsd (" + std::to_string(reg_sigma_m) +
                      " m) + height x tan(" + std::to_string(attitude_sigma_deg) +
                      " deg attitude sigma) (" + std::to_string(attitude_sigma_m) +
                      " m) + the raster's own error (" + std::to_string(raster_sigma_m) +
                      " m), in quadrature";
  out->confidence = reg.confidence;
  out->pose_method = "ground plane";
  if (options.resection) RefineByResection(view, satellite, dem, options, out);
  const LatLon fix_ll{out->lat, out->lon};

  if (out->prior) {
    out->prior_shift_m = DistanceM(*out->prior, fix_ll);
    const double limit = options.max_prior_shift_ratio * out->prior_radius_m;
    if (*out->prior_shift_m > limit) {
      out->status = "rejected";
      out->reason = "the fix lies " + std::to_string(*out->prior_shift_m) + " m from its " +
                    out->prior_source + " prior, outside the window (" + std::to_string(limit) +
                    " m)";
      return;
    }
  }
  out->status = "ok";
}

}  // namespace geoalign
