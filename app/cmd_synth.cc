#include <cstdio>
#include <cstring>

#include "app/cli.h"
#include "app/commands.h"
#include "core/error.h"
#include "synth/survey.h"

namespace geoalign {

int RunSynth(int argc, char** argv) {
  // The preset's values become the flags' defaults; flags given override them.
  std::string preset = "test";
  bool help = false;
  for (int i = 1; i < argc; ++i) {
    if (i + 1 < argc && std::strcmp(argv[i], "--preset") == 0) preset = argv[i + 1];
    help |= std::strcmp(argv[i], "--help") == 0 || std::strcmp(argv[i], "-h") == 0;
  }
  SynthSurveyOptions o;
  try {
    const std::string preset_path = FindSynthPreset(preset);
    try {
      ApplySynthOptionsJson(ReadJsonFile(preset_path), &o);
    } catch (const std::invalid_argument& e) {
      throw BadInput(preset_path, e.what());
    }
  } catch (const Error&) {
    if (!help) throw;  // --help works without the presets (built-in defaults shown)
  }
  CLI::App app("Generate a synthetic survey (world, flight photos, satellite image, truth)",
               "synth");
  CommonFlags common;
  AddCommonFlags(&app, &common);
  std::string flight = FlightPatternName(o.flight.pattern);
  app.add_option("--out", o.out_dir, "Output folder")->required();
  app.add_option("--preset", preset, "demo, test, or a preset .json file")->capture_default_str();
  app.add_option("--seed", o.seed, "Random seed")->capture_default_str();
  app.add_option("--lat", o.lat_deg, "Site origin latitude (deg)")->capture_default_str();
  app.add_option("--lon", o.lon_deg, "Site origin longitude (deg)")->capture_default_str();
  app.add_option("--origin-height", o.origin_height_m,
                 "Ellipsoidal height of the ground at the origin (m)")
      ->capture_default_str();
  app.add_option("--flight", flight, "grid, orbit, spiral or nadir-line")->capture_default_str();
  app.add_option("--num-images", o.flight.num_images, "Number of photos")->capture_default_str();
  app.add_option("--altitude", o.flight.altitude_m,
                 "Flight altitude above the origin's ground (m); spiral: start")
      ->capture_default_str();
  app.add_option("--altitude-end", o.flight.altitude_end_m, "Spiral end altitude (m)")
      ->capture_default_str();
  app.add_option("--front-overlap", o.flight.front_overlap, "Grid/line front overlap (0..1)")
      ->capture_default_str();
  app.add_option("--side-overlap", o.flight.side_overlap, "Grid side overlap (0..1)")
      ->capture_default_str();
  app.add_option("--heading-deg", o.flight.heading_deg, "Bearing of the flight lines (deg)")
      ->capture_default_str();
  app.add_option("--tilt-deg", o.flight.tilt_deg,
                 "Camera tilt from nadir (deg); orbit/spiral: 0 = 45")
      ->capture_default_str();
  app.add_option("--radius", o.flight.radius_m, "Orbit/spiral radius (m); 0 = altitude * tan(tilt)")
      ->capture_default_str();
  app.add_option("--altitude-noise-m", o.flight.altitude_noise_m,
                 "The altitude hold's error: each photo's height (sigma, m)")
      ->capture_default_str();
  app.add_option("--attitude-noise-deg", o.flight.attitude_noise_deg, "Random attitude sigma (deg)")
      ->capture_default_str();
  app.add_option("--width", o.camera.width, "Image width (px)")->capture_default_str();
  app.add_option("--height", o.camera.height, "Image height (px)")->capture_default_str();
  app.add_option("--focal", o.camera.focal_px, "Focal length (px)")->capture_default_str();
  app.add_option("--k1", o.camera.k1, "Radial distortion k1")->capture_default_str();
  app.add_option("--k2", o.camera.k2, "Radial distortion k2")->capture_default_str();
  app.add_option("--gps", o.gps, "GPS in EXIF: noisy or none")->capture_default_str();
  app.add_option("--gps-noise-m", o.gps_noise_m, "Horizontal GPS noise sigma (m)")
      ->capture_default_str();
  app.add_option("--xmp", o.xmp, "DJI XMP in the photos: none or dji (relative altitude, gimbal)")
      ->capture_default_str();
  app.add_option("--gps-altitude-drift-m", o.gps_altitude_drift_m,
                 "GPS altitude drift over the flight (m, a random walk)")
      ->capture_default_str();
  app.add_option("--gps-vertical-noise-m", o.gps_vertical_noise_m, "Vertical GPS noise sigma (m)")
      ->capture_default_str();
  app.add_option("--satellite-gsd", o.satellite_gsd_m, "Satellite image GSD (m)")
      ->capture_default_str();
  app.add_option("--satellite-extent", o.satellite_extent_factor,
                 "Satellite side / flight footprint side")
      ->capture_default_str();
  app.add_option("--texture", o.texture_path,
                 "Drape this georeferenced raster as the ground (site moves into it)");
  app.add_option("--relief", o.relief_m, "Terrain relief amplitude (m)")->capture_default_str();
  app.add_option("--slope-percent", o.slope_percent, "Regional ground slope (percent)")
      ->capture_default_str();
  app.add_option("--slope-azimuth-deg", o.slope_azimuth_deg,
                 "Compass bearing the ground falls towards (deg)")
      ->capture_default_str();
  app.add_option("--samples", o.photo_samples_per_axis, "Photo supersampling per axis")
      ->capture_default_str();
  app.add_option("--splat-spacing", o.splat_spacing_m,
                 "Also write OUT/splats_world.ply: the world as 3D Gaussian splats on a grid of "
                 "this step (m); 0 = none")
      ->capture_default_str();
  if (auto code = ParseCommandLine(&app, argc, argv)) return *code;
  try {
    o.flight.pattern = FlightPatternFromName(flight);
  } catch (const std::invalid_argument& e) {
    throw UsageError(std::string("--flight: ") + e.what());
  }
  if (!o.texture_path.empty()) RequireReadableFile(o.texture_path, "--texture");
  o.num_threads = common.threads;
  CliSession session(common);
  const SynthSurveyReport r = GenerateSynthSurvey(o, session.progress());
  std::printf("synth: %d photos, %s (%dx%d at %.2f m, EPSG:%d), %s in %.1f s\n", r.num_images,
              r.satellite_path.c_str(), r.satellite_width, r.satellite_height, r.satellite_gsd_m,
              r.epsg, r.truth_path.c_str(), r.time_total_s);
  if (!r.splats_path.empty())
    std::printf("synth: %d splats, %s\n", r.num_splats, r.splats_path.c_str());
  return 0;
}

}  // namespace geoalign
