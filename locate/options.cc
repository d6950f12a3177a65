#include "locate/options.h"

#include <cmath>

#include "core/camera.h"

namespace geoalign {
namespace {

bool Fail(std::string* error, const std::string& message) {
  if (error) *error = message;
  return false;
}

}  // namespace

bool TrackSmoothingOptions::IsValid(std::string* error) const {
  if (min_fixes < 3 || !(accel_sigma_m_s2 > 0) || !(flag_sigmas > 0) || !(flag_min_m >= 0))
    return Fail(error, "smoothing: min_fixes >= 3, accel sigma > 0, flag sigmas > 0, min >= 0");
  return true;
}

bool LocateOptions::IsValid(std::string* error) const {
  if (working_px < 64) return Fail(error, "working_px must be >= 64");
  if (pitch_deg && !(*pitch_deg >= -135 && *pitch_deg <= -45))
    return Fail(error, "pitch_deg must be within [-135, -45] (-90 = straight down)");
  if (roll_deg && !(std::abs(*roll_deg) <= 45)) return Fail(error, "roll_deg must be within +-45");
  if (!(attitude_sigma_deg >= 0) || !(assumed_attitude_sigma_deg >= 0))
    return Fail(error, "attitude sigmas must be >= 0");
  if (altitude_m && !(*altitude_m > 0)) return Fail(error, "altitude_m must be > 0");
  if (ground_height_m && !std::isfinite(*ground_height_m))
    return Fail(error, "ground_height_m must be finite");
  if (!(scale_tolerance > 0 && scale_tolerance < 1))
    return Fail(error, "scale_tolerance must be within (0, 1)");
  if (!(yaw_tolerance_deg > 0 && yaw_tolerance_deg <= 180))
    return Fail(error, "yaw_tolerance_deg must be within (0, 180]");
  if (!(gps_radius_m > 0)) return Fail(error, "gps_radius_m must be > 0");
  if (prior_lat.has_value() != prior_lon.has_value())
    return Fail(error, "prior_lat and prior_lon go together");
  if (prior_lat && !(std::abs(*prior_lat) <= 90 && std::abs(*prior_lon) <= 180))
    return Fail(error, "prior_lat/prior_lon out of range");
  if (!(prior_radius_m > 0)) return Fail(error, "prior_radius_m must be > 0");
  if (!(sequence_radius_m > 0) || !(sequence_growth_m_per_s >= 0) || !(sequence_interval_s > 0) ||
      !(max_sequence_radius_m >= sequence_radius_m))
    return Fail(error,
                "sequence prior: radius > 0, growth >= 0, interval > 0, max radius >= radius");
  if (!(anchor_radius_m > 0) || !(anchor_growth_m_per_s >= 0))
    return Fail(error, "anchor prior: radius > 0, growth >= 0");
  if (camera_width < 0 || camera_height < 0 || (camera_width > 0) != (camera_height > 0))
    return Fail(error, "camera_width and camera_height: both > 0, or both 0 (any size)");
  if (!(max_prior_shift_ratio >= 1)) return Fail(error, "max_prior_shift_ratio must be >= 1");
  if (!camera_model.empty()) {
    try {
      const CameraModelId model = CameraModelFromName(camera_model);
      if (static_cast<int>(camera_params.size()) != CameraModelNumParams(model))
        return Fail(error, "camera_params: " + camera_model + " takes " +
                               std::to_string(CameraModelNumParams(model)) + " parameters");
    } catch (const std::invalid_argument&) {
      return Fail(error, "camera_model: unknown '" + camera_model + "'");
    }
  } else if (!camera_params.empty()) {
    return Fail(error, "camera_params need camera_model");
  }
  if (!(min_texture_std >= 0)) return Fail(error, "min_texture_std must be >= 0");
  if (!(satellite_sigma_px >= 0)) return Fail(error, "satellite_sigma_px must be >= 0");
  if (!(resection_threshold_px > 0) || min_resection_points < 6 || !(max_resection_shift_ratio > 0))
    return Fail(error, "resection: threshold > 0, at least 6 points, shift ratio > 0");
  if (!smoothing.IsValid(error)) return false;
  std::string sub;
  if (!registration.IsValid(&sub)) return Fail(error, "registration: " + sub);
  return true;
}

}  // namespace geoalign
