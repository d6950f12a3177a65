// Ray-casting throughput on the synthetic world (height grid terrain plus
// buildings and trees) at 1200 x 900, and the time to generate the demo
// survey. Prints figures; not a test.
//   bench_raycast [--threads N] [--skip-demo] [--out DIR]
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <string>

#include "core/error.h"
#include "core/parallel.h"
#include "render/raycaster.h"
#include "synth/flight.h"
#include "synth/photo.h"
#include "synth/survey.h"
#include "synth/world.h"

using namespace geoalign;

namespace {
double Now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}
}  // namespace

int main(int argc, char** argv) {
  int threads = 0;
  bool skip_demo = false;
  std::string out = (std::filesystem::temp_directory_path() / "geoalign_bench_demo").string();
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--threads") && i + 1 < argc)
      threads = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--skip-demo"))
      skip_demo = true;
    else if (!std::strcmp(argv[i], "--out") && i + 1 < argc)
      out = argv[++i];
  }
  try {
    const int nthreads = EffectiveNumThreads(threads);
    double t0 = Now();
    SynthWorldOptions wo;
    wo.half_extent_m = 400;
    const SynthWorld world = SynthWorld::Generate(wo, 2026);
    const auto caster = world.BuildCaster();
    std::printf(
        "world: %zu triangles (%d x %d height grid, %zu buildings, %zu trees), built in %.2f s\n",
        caster->NumTriangles(), world.terrain().cols, world.terrain().rows,
        world.buildings().size(), world.trees().size(), Now() - t0);

    SynthCameraOptions cam;
    cam.width = 1200;
    cam.height = 900;
    cam.focal_px = 1000;
    const Camera camera = cam.ToCamera();
    const Rigid3 pose = CamFromWorldLooking(Eigen::Vector3d(10, -20, 100), 20, 0);
    const RayGenerator rays = PinholeRays(camera, pose);
    CastImageRays(*caster, cam.width, cam.height, rays, nthreads);  // warm up
    const int reps = 10;
    t0 = Now();
    int64_t hits = 0;
    for (int r = 0; r < reps; ++r)
      hits += CastImageRays(*caster, cam.width, cam.height, rays, nthreads);
    double dt = Now() - t0;
    const double n = static_cast<double>(reps) * cam.width * cam.height;
    std::printf(
        "primary rays, pinhole 1200x900, %d threads: %.2f Mrays/s (%.1f ms per image, %.1f%% "
        "hits)\n",
        nthreads, n / dt / 1e6, dt / reps * 1e3, 100.0 * hits / n);

    // Same with radial distortion (undistortion per pixel).
    cam.k1 = -0.05;
    const RayGenerator rays_k = PinholeRays(cam.ToCamera(), pose);
    t0 = Now();
    for (int r = 0; r < 3; ++r) CastImageRays(*caster, cam.width, cam.height, rays_k, nthreads);
    dt = Now() - t0;
    std::printf("primary rays with k1 distortion: %.2f Mrays/s\n",
                3.0 * cam.width * cam.height / dt / 1e6);

    // A full photo: shading, shadow rays, 1 and 2x2 samples.
    for (int spp : {1, 2}) {
      PhotoRenderOptions po;
      po.samples_per_axis = spp;
      po.num_threads = nthreads;
      t0 = Now();
      RenderSynthPhoto(world, *caster, camera, pose, SurveyDayLook(1), po, 1);
      dt = Now() - t0;
      std::printf(
          "shaded photo 1200x900, %dx%d samples, sun shadows: %.2f s (%.2f M camera rays/s)\n", spp,
          spp, dt, spp * spp * 1200.0 * 900 / dt / 1e6);
    }

    if (!skip_demo) {
      SynthSurveyOptions o;
      ApplySynthOptionsJson(ReadJsonFile(FindSynthPreset("demo")), &o);
      o.out_dir = out;
      o.num_threads = nthreads;
      std::filesystem::remove_all(out);
      const SynthSurveyReport r = GenerateSynthSurvey(o);
      std::printf(
          "demo preset: %d photos %dx%d + satellite %dx%d: %.1f s (world %.1f s, photos %.1f s, "
          "satellite %.1f s) -> %s\n",
          r.num_images, o.camera.width, o.camera.height, r.satellite_width, r.satellite_height,
          r.time_total_s, r.time_world_s, r.time_photos_s, r.time_satellite_s, out.c_str());
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
  return 0;
}
