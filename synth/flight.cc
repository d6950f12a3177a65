#include "synth/flight.h"

#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>

#include "synth/noise.h"

namespace geoalign {

FlightPattern FlightPatternFromName(const std::string& name) {
  if (name == "grid") return FlightPattern::kGrid;
  if (name == "orbit") return FlightPattern::kOrbit;
  if (name == "spiral") return FlightPattern::kSpiral;
  if (name == "nadir-line") return FlightPattern::kNadirLine;
  throw std::invalid_argument("unknown flight '" + name + "' (grid, orbit, spiral, nadir-line)");
}

std::string FlightPatternName(FlightPattern pattern) {
  switch (pattern) {
    case FlightPattern::kGrid:
      return "grid";
    case FlightPattern::kOrbit:
      return "orbit";
    case FlightPattern::kSpiral:
      return "spiral";
    case FlightPattern::kNadirLine:
      return "nadir-line";
  }
  return "?";
}

bool SynthCameraOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& m) {
    if (error) *error = m;
    return false;
  };
  if (width < 16 || height < 16 || width > 20000 || height > 20000)
    return fail("image size must be in 16..20000 px");
  if (!(focal_px > 1)) return fail("focal length must be > 1 px");
  if (std::abs(k1) > 0.5 || std::abs(k2) > 0.5) return fail("distortion |k1|, |k2| must be <= 0.5");
  if (!(sensor_width_mm > 0)) return fail("sensor width must be > 0 mm");
  return true;
}

Camera SynthCameraOptions::ToCamera() const {
  Camera camera;
  camera.width = width;
  camera.height = height;
  const double cx = width / 2.0, cy = height / 2.0;
  if (k2 != 0) {
    camera.model = CameraModelId::kRadial;
    camera.params = {focal_px, cx, cy, k1, k2};
  } else if (k1 != 0) {
    camera.model = CameraModelId::kSimpleRadial;
    camera.params = {focal_px, cx, cy, k1};
  } else {
    camera.model = CameraModelId::kSimplePinhole;
    camera.params = {focal_px, cx, cy};
  }
  return camera;
}

bool FlightOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& m) {
    if (error) *error = m;
    return false;
  };
  if (num_images < 1 || num_images > 100000) return fail("number of images must be in 1..100000");
  if (!(altitude_m > 1 && altitude_m < 20000)) return fail("altitude must be in 1..20000 m");
  if (pattern == FlightPattern::kSpiral && !(altitude_end_m > 1 && altitude_end_m < 20000)) {
    return fail("spiral end altitude must be in 1..20000 m");
  }
  if (!(front_overlap >= 0 && front_overlap < 0.98))
    return fail("front overlap must be in [0, 0.98)");
  if (!(side_overlap >= 0 && side_overlap < 0.98)) return fail("side overlap must be in [0, 0.98)");
  if (!(tilt_deg >= 0 && tilt_deg < 80)) return fail("tilt must be in [0, 80) degrees");
  if (radius_m < 0) return fail("radius must be >= 0");
  if (!(altitude_noise_m >= 0 && altitude_noise_m < 50))
    return fail("altitude noise must be in 0..50 m");
  if (!(attitude_noise_deg >= 0 && attitude_noise_deg < 20))
    return fail("attitude noise must be in [0, 20) degrees");
  return true;
}

Rigid3 CamFromWorldLooking(const Eigen::Vector3d& center, double yaw_deg, double tilt_deg) {
  const double yaw = RadFromDeg(yaw_deg), tilt = RadFromDeg(tilt_deg);
  const Eigen::Vector3d h(std::sin(yaw), std::cos(yaw), 0.0);  // the bearing on the ground
  const Eigen::Vector3d z = std::cos(tilt) * Eigen::Vector3d(0, 0, -1) + std::sin(tilt) * h;
  const Eigen::Vector3d y = -(std::cos(tilt) * h + std::sin(tilt) * Eigen::Vector3d(0, 0, 1));
  const Eigen::Vector3d x = y.cross(z);
  Eigen::Matrix3d world_from_cam;
  world_from_cam << x, y, z;
  const Eigen::Matrix3d cam_from_world = world_from_cam.transpose();
  return Rigid3(Eigen::Quaterniond(cam_from_world), -cam_from_world * center);
}

void YawTiltOfCamFromWorld(const Rigid3& cam_from_world, double* yaw_deg, double* tilt_deg) {
  const Eigen::Matrix3d world_from_cam = cam_from_world.rotation.toRotationMatrix().transpose();
  const Eigen::Vector3d up = -world_from_cam.col(1), axis = world_from_cam.col(2);
  Eigen::Vector2d g = up.head<2>();
  if (g.norm() < 1e-9) g = axis.head<2>();
  *yaw_deg = WrapDegrees360(DegFromRad(std::atan2(g.x(), g.y())));
  *tilt_deg = DegFromRad(std::acos(std::clamp(-axis.z(), -1.0, 1.0)));
}

namespace {

// A planned camera: centre, bearing of the image's top edge, tilt.
struct Waypoint {
  Eigen::Vector3d center;
  double yaw_deg, tilt_deg;
};

// The flight's geometry: its lines' directions and the photo spacing.
struct FlightLines {
  double alt;
  Eigen::Vector2d c0;
  Eigen::Vector2d along, across;  // across: to the right of the flight direction
  double step_along, step_across;
};

FlightLines LinesOf(const FlightOptions& options, const SynthCameraOptions& camera) {
  FlightLines l;
  l.alt = options.altitude_m;
  l.c0 = options.center;
  const double heading = RadFromDeg(options.heading_deg);
  l.along = Eigen::Vector2d(std::sin(heading), std::cos(heading));
  l.across = Eigen::Vector2d(l.along.y(), -l.along.x());
  const double foot_along = l.alt * camera.height / camera.focal_px;
  const double foot_across = l.alt * camera.width / camera.focal_px;
  l.step_along = std::max(0.5, (1 - options.front_overlap) * foot_along);
  l.step_across = std::max(0.5, (1 - options.side_overlap) * foot_across);
  return l;
}

// Grid: serpentine strips along the heading.
void GridWaypoints(const FlightOptions& options, const FlightLines& l,
                   std::vector<Waypoint>* plans) {
  const int n = options.num_images;
  int strips =
      std::max(1, static_cast<int>(std::lround(std::sqrt(n * l.step_along / l.step_across))));
  strips = std::min(strips, n);
  const int per_strip = (n + strips - 1) / strips;
  for (int s = 0; s < strips; ++s) {
    const bool reverse = s % 2 == 1;
    for (int k = 0; k < per_strip && static_cast<int>(plans->size()) < n; ++k) {
      const int kk = reverse ? per_strip - 1 - k : k;
      const Eigen::Vector2d p = l.c0 + (kk - (per_strip - 1) / 2.0) * l.step_along * l.along +
                                (s - (strips - 1) / 2.0) * l.step_across * l.across;
      plans->push_back({Eigen::Vector3d(p.x(), p.y(), l.alt),
                        options.heading_deg + (reverse ? 180.0 : 0.0), options.tilt_deg});
    }
  }
}

// Orbit or spiral around the centre, looking at it.
void OrbitWaypoints(const FlightOptions& options, const FlightLines& l,
                    std::vector<Waypoint>* plans) {
  const int n = options.num_images;
  const double alt = l.alt;
  const double tilt = options.tilt_deg > 0 ? options.tilt_deg : 45.0;
  const bool spiral = options.pattern == FlightPattern::kSpiral;
  const double turns = spiral ? options.spiral_turns : 1.0;
  for (int k = 0; k < n; ++k) {
    const double t = n > 1 ? static_cast<double>(k) / (spiral ? n - 1 : n) : 0.0;
    const double a = spiral ? alt + t * (options.altitude_end_m - alt) : alt;
    const double radius = options.radius_m > 0 ? options.radius_m : a * std::tan(RadFromDeg(tilt));
    const double angle = 2 * M_PI * turns * t;  // bearing of the camera seen from the centre
    const Eigen::Vector2d p = l.c0 + radius * Eigen::Vector2d(std::sin(angle), std::cos(angle));
    // Look at the centre: bearing back to it, tilt from the geometry.
    const double look_tilt = DegFromRad(std::atan2(radius, a));
    plans->push_back({Eigen::Vector3d(p.x(), p.y(), a), DegFromRad(angle) + 180.0, look_tilt});
  }
}

}  // namespace

std::vector<FlightPose> PlanFlight(const FlightOptions& options, const SynthCameraOptions& camera,
                                   uint64_t seed) {
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument("FlightOptions: " + error);
  if (!camera.IsValid(&error)) throw std::invalid_argument("SynthCameraOptions: " + error);
  std::vector<Waypoint> plans;
  const FlightLines lines = LinesOf(options, camera);
  switch (options.pattern) {
    case FlightPattern::kGrid:
      GridWaypoints(options, lines, &plans);
      break;
    case FlightPattern::kNadirLine: {
      const int n = options.num_images;
      for (int k = 0; k < n; ++k) {
        const Eigen::Vector2d p = lines.c0 + (k - (n - 1) / 2.0) * lines.step_along * lines.along;
        plans.push_back(
            {Eigen::Vector3d(p.x(), p.y(), lines.alt), options.heading_deg, options.tilt_deg});
      }
      break;
    }
    case FlightPattern::kOrbit:
    case FlightPattern::kSpiral:
      OrbitWaypoints(options, lines, &plans);
      break;
  }

  // The cameras, with random attitude jitter.
  std::mt19937_64 rng(HashU64(seed ^ 0xF11647ull));
  std::normal_distribution<double> noise(0.0, RadFromDeg(options.attitude_noise_deg));
  // The altitude hold's error: its own generator (flights without it keep
  // the attitude jitter they always had).
  std::mt19937_64 hold_rng(HashU64(seed ^ 0xA17ull));
  std::normal_distribution<double> hold(0.0, 1.0);
  std::vector<FlightPose> poses;
  for (Waypoint plan : plans) {
    if (options.altitude_noise_m > 0) plan.center.z() += options.altitude_noise_m * hold(hold_rng);
    FlightPose pose;
    pose.center = plan.center;
    Rigid3 cam_from_world = CamFromWorldLooking(plan.center, plan.yaw_deg, plan.tilt_deg);
    if (options.attitude_noise_deg > 0) {
      const Eigen::Quaterniond jitter(Eigen::AngleAxisd(noise(rng), Eigen::Vector3d::UnitX()) *
                                      Eigen::AngleAxisd(noise(rng), Eigen::Vector3d::UnitY()) *
                                      Eigen::AngleAxisd(noise(rng), Eigen::Vector3d::UnitZ()));
      const Eigen::Quaterniond r = (jitter * cam_from_world.rotation).normalized();
      cam_from_world = Rigid3(r, -(r * plan.center));
    }
    pose.cam_from_world = cam_from_world;
    YawTiltOfCamFromWorld(cam_from_world, &pose.grid_yaw_deg, &pose.tilt_deg);
    poses.push_back(pose);
  }
  return poses;
}

double FlightHalfExtent(const std::vector<FlightPose>& poses, const SynthCameraOptions& camera,
                        const Eigen::Vector2d& center) {
  double half = 0;
  const Camera cam = camera.ToCamera();
  for (const FlightPose& pose : poses) {
    const Eigen::Matrix3d world_from_cam =
        pose.cam_from_world.rotation.toRotationMatrix().transpose();
    for (double u : {0.0, 1.0}) {
      for (double v : {0.0, 1.0}) {
        const Eigen::Vector3d d_cam(((u * camera.width) - cam.PrincipalX()) / camera.focal_px,
                                    ((v * camera.height) - cam.PrincipalY()) / camera.focal_px,
                                    1.0);
        const Eigen::Vector3d d = world_from_cam * d_cam;
        // Corner rays that do not come down within 80 degrees count at that angle.
        const double dz = std::min(d.z(), -0.17 * d.head<2>().norm());
        const double t = pose.center.z() / -dz;
        const Eigen::Vector2d g = pose.center.head<2>() + t * d.head<2>() - center;
        half = std::max({half, std::abs(g.x()), std::abs(g.y())});
      }
    }
  }
  return half;
}

}  // namespace geoalign
