#pragma once
// Drone flights over the synthetic world: camera poses in the world frame
// (x East, y North, z Up; see synth_world.h) for a lawnmower grid, an orbit,
// a descending spiral and a single nadir line.

#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/camera.h"
#include "core/transforms.h"

namespace geoalign {

enum class FlightPattern { kGrid, kOrbit, kSpiral, kNadirLine };
// "grid", "orbit", "spiral", "nadir-line"; throws std::invalid_argument otherwise.
FlightPattern FlightPatternFromName(const std::string& name);
std::string FlightPatternName(FlightPattern pattern);

// The camera of the flight (COLMAP convention: principal point at W/2, H/2).
struct SynthCameraOptions {
  int width = 1000;
  int height = 750;
  double focal_px = 850;  // focal length in pixels
  double k1 = 0.0;        // radial distortion; model SIMPLE_PINHOLE, SIMPLE_RADIAL or RADIAL
  double k2 = 0.0;
  double sensor_width_mm = 6.4;  // for the EXIF focal length in mm
  bool IsValid(std::string* error) const;
  Camera ToCamera() const;
  double FocalLengthMm() const { return focal_px * sensor_width_mm / width; }
  // 35 mm equivalent: the film diagonal (43.27 mm) over the image diagonal,
  // as reconstruct/exif.h reads it back.
  double FocalLength35mm() const { return focal_px * 43.2666 / std::hypot(width, height); }
};

struct FlightOptions {
  FlightPattern pattern = FlightPattern::kGrid;
  int num_images = 30;
  double altitude_m = 100;        // above z = 0 (the ground at the origin); spiral: start
  double altitude_end_m = 121.5;  // spiral: end altitude
  double front_overlap = 0.75;    // grid / nadir-line, along track
  double side_overlap = 0.65;     // grid, between strips
  double heading_deg = 0;         // compass bearing of the flight lines (grid, nadir-line)
  double tilt_deg = 0;            // grid / nadir-line: forward tilt from nadir;
                                  // orbit / spiral: tilt towards the centre (0 = 45)
  double radius_m = 0;            // orbit / spiral radius; 0 = altitude * tan(tilt)
  double spiral_turns = 1.5;
  double attitude_noise_deg = 1.0;  // random roll/pitch/yaw of each photo (sigma)
  double altitude_noise_m = 0.0;    // the altitude hold's error: each photo's height (sigma)
  Eigen::Vector2d center = Eigen::Vector2d::Zero();  // world x, y of the flight's centre
  bool IsValid(std::string* error) const;
};

struct FlightPose {
  Rigid3 cam_from_world;
  Eigen::Vector3d center = Eigen::Vector3d::Zero();  // world frame
  double grid_yaw_deg =
      0;                // bearing from grid north (+y) of the image's up direction on the ground
  double tilt_deg = 0;  // angle between the optical axis and straight down
};

// Deterministic in (options, camera, seed).
std::vector<FlightPose> PlanFlight(const FlightOptions& options, const SynthCameraOptions& camera,
                                   uint64_t seed);

// The pose of a camera at `center` whose image top faces bearing `yaw_deg`
// (clockwise from +y) and whose optical axis is tilted `tilt_deg` from
// straight down towards that bearing.
Rigid3 CamFromWorldLooking(const Eigen::Vector3d& center, double yaw_deg, double tilt_deg);
// Bearing (clockwise from +y) of the image's up direction projected on the
// ground, and the tilt of the optical axis from nadir.
void YawTiltOfCamFromWorld(const Rigid3& cam_from_world, double* yaw_deg, double* tilt_deg);

// Half the side of the square (centred on options.center) that holds every
// photo's ground footprint, for a flat ground at z = 0.
double FlightHalfExtent(const std::vector<FlightPose>& poses, const SynthCameraOptions& camera,
                        const Eigen::Vector2d& center);

}  // namespace geoalign
