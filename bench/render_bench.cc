// Benchmarks of render/: the splat rasterizer at 200k splats / 1024x1024 and
// 1M splats / 2048x2048 (targets on 2 cores: <= 0.3 s and <= 2 s), its
// memory per splat, and the true orthophoto of the demo survey at
// 2048x2048 (target <= 10 s). Prints figures and the floor of the work; not
// a test. Usage: bench_render [--threads N] [--repeat R] [--quick] [--baseline]
//                     [--process] [--compare-binary PATH] [--keep DIR]
// (--baseline: the x86-64 baseline compositor instead of the AVX2+FMA one;
// --process: only `geoalign render` as a whole process (PLY read, render, PNG
// write) on the same clouds written as PLY, targets 1.0 s and 0.3 s wall;
// --compare-binary: another geoalign binary timed alternately in the same run,
// and the ratio printed; --keep DIR: the PLYs written there once and kept).

#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "bench/bench_util.h"
#include "core/huge_pages.h"
#include "core/ply_io.h"
#include "render/image_io.h"
#include "render/splat_rasterizer.h"
#include "render/true_ortho.h"
#include "render/view.h"
#include "synth/flight.h"
#include "synth/photo.h"
#include "synth/world.h"

namespace geoalign {
namespace {

using bench::CpuSeconds;

std::string LoadAverage() {
  std::ifstream in("/proc/loadavg");
  std::string a, b, c;
  in >> a >> b >> c;
  return a + " " + b + " " + c;
}

// A nadir-scene-like cloud: flattish Gaussians over a 100 m x 100 m site
// with 0..8 m of relief, sizes log-uniform 5..50 cm, SH degree 3.
GaussianSplats SiteSplats(int n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> xy(0.0f, 100.0f), z(0.0f, 8.0f),
      ls(std::log(0.05f), std::log(0.5f));
  std::normal_distribution<float> g(0.0f, 1.0f);
  GaussianSplats s;
  s.sh_degree = 3;
  const int k = s.NumShCoefficients();
  s.positions.reserve(3 * static_cast<size_t>(n));
  s.sh.reserve(3 * static_cast<size_t>(k) * static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) {
    s.positions.insert(s.positions.end(), {xy(rng), xy(rng), z(rng)});
    for (int j = 0; j < k; ++j) {
      for (int c = 0; c < 3; ++c) s.sh.push_back(j == 0 ? g(rng) : 0.2f * g(rng));
    }
    s.opacity_logit.push_back(1.5f * g(rng) + 1.0f);
    const float a = ls(rng), b = ls(rng);
    s.log_scales.insert(s.log_scales.end(), {a, b, std::min(a, b) - 1.5f});
    s.rotations.insert(s.rotations.end(), {g(rng), 0.3f * g(rng), 0.3f * g(rng), g(rng)});
  }
  return s;
}

size_t SplatBytes(const GaussianSplats& s) {
  return sizeof(float) * (s.positions.size() + s.sh.size() + s.opacity_logit.size() +
                          s.log_scales.size() + s.rotations.size());
}

void BenchSplats(int n, int size, double target_s, int threads, int repeat, bool dispatch) {
  const GaussianSplats s = SiteSplats(n, 42);
  NadirView view;
  view.center = Eigen::Vector2d(50, 50);
  view.gsd = 100.0 / size;
  view.width = view.height = size;
  SplatRenderOptions options;
  options.num_threads = threads;
  options.cpu_dispatch = dispatch;
  RgbaImageF img;
  double best = 1e30, best_cpu = 1e30;
  SplatRenderReport best_rep;
  for (int r = 0; r < repeat; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    const double c0 = CpuSeconds();
    const SplatRenderReport rep = RenderSplats(s, view, options, &img);
    const double t = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    best_cpu = std::min(best_cpu, CpuSeconds() - c0);
    if (t < best) {
      best = t;
      best_rep = rep;
    }
  }
  double coverage = 0;
  for (size_t i = 3; i < img.data.size(); i += 4) coverage += img.data[i];
  coverage /= static_cast<double>(size) * size;
  const double splat_bytes = static_cast<double>(SplatBytes(s)) / n;
  const double work_bytes = static_cast<double>(best_rep.work_bytes) / n;
  const double image_bytes = 16.0 * size * size;
  // On a shared machine wall time is inflated by other processes; CPU time /
  // threads is what the render takes on idle cores.
  const double idle = best_cpu / threads;
  std::printf(
      "splats %d at %dx%d (SH 3, %d threads, %s compositor): wall %.3f s, cpu %.3f s -> "
      "%.3f s on %d idle cores (target %.1f s) %s\n",
      n, size, size, threads, best_rep.kernel.c_str(), best, best_cpu, idle, threads, target_s,
      idle <= target_s ? "ok" : "OVER");
  std::printf(
      "  project %.3f s, sort %.3f s, bin %.3f s, composite %.3f s; visible %lld, tile entries "
      "%lld (%.1f per splat), evaluations %lld, blended %lld (%.1f per pixel), mean alpha "
      "%.3f\n",
      best_rep.preprocess_s, best_rep.sort_s, best_rep.binning_s, best_rep.composite_s,
      static_cast<long long>(best_rep.num_visible),
      static_cast<long long>(best_rep.num_tile_entries),
      static_cast<double>(best_rep.num_tile_entries) / std::max(1, n),
      static_cast<long long>(best_rep.num_evaluations),
      static_cast<long long>(best_rep.num_blended),
      static_cast<double>(best_rep.num_blended) / (static_cast<double>(size) * size), coverage);
  std::printf(
      "  memory: splats %.0f B/splat (input), rasterizer %.1f B/splat (+ image %.0f MB "
      "float RGBA)\n",
      splat_bytes, work_bytes, image_bytes / 1e6);
  // The floor: read every splat once (at ~10 GB/s), ~400 flops per splat
  // (EWA + SH 3) and ~30 flops (one exp) per blended (pixel, splat) pair, on
  // `threads` cores at ~2 Gflop/s scalar each; the SIMD floor does the
  // per-pixel flops 8 to a vector (16 Gflop/s a core), the rest as before.
  const double read_s = splat_bytes * n / 10e9;
  const double splat_s = 400.0 * n / (2e9 * threads);
  const double pixel_s = 30.0 * best_rep.num_blended / (2e9 * threads);
  const double floor_s = read_s + splat_s + pixel_s;
  const double simd_floor_s = read_s + splat_s + pixel_s / 8;
  std::printf(
      "  floor: read %.0f MB %.3f s + per-splat %.3f s + per-pixel %.3f s = %.3f s; "
      "measured is %.1fx the floor\n",
      splat_bytes * n / 1e6, read_s, splat_s, pixel_s, floor_s, idle / floor_s);
  std::printf(
      "  SIMD floor (per-pixel work 8 lanes wide): %.3f s + %.3f s + %.3f s = %.3f s; "
      "measured is %.1fx it\n",
      read_s, splat_s, pixel_s / 8, simd_floor_s, idle / simd_floor_s);
}

// The demo survey's flight (samples/demo.json: 30 photos of 1000x750,
// f = 850 px, k1 = -0.03, grid at 100 m, heading 20) over a synthetic world;
// photos rendered (not timed), then the true orthophoto at 2048x2048 over the
// flight's footprint, surface = the world geometry (as a reconstruction's
// height field would be).
void BenchTrueOrtho(int threads) {
  SynthWorldOptions wo;
  wo.half_extent_m = 300;
  const SynthWorld world = SynthWorld::Generate(wo, 2026);
  const std::unique_ptr<RayCaster> caster = world.BuildCaster();
  SynthCameraOptions co;
  co.width = 1000;
  co.height = 750;
  co.focal_px = 850;
  co.k1 = -0.03;
  FlightOptions fo;
  fo.num_images = 30;
  fo.altitude_m = 100;
  fo.heading_deg = 20;
  const std::vector<FlightPose> poses = PlanFlight(fo, co, 2026);
  PhotoRenderOptions po;
  po.samples_per_axis = 1;
  po.num_threads = threads;
  const SynthAppearance look = SurveyDayLook(2026);
  std::vector<TrueOrthoPhoto> photos;
  for (size_t i = 0; i < poses.size(); ++i) {
    TrueOrthoPhoto p;
    p.pose.name = std::to_string(i);
    p.pose.camera = co.ToCamera();
    p.pose.cam_from_world = poses[i].cam_from_world;
    p.image = RenderSynthPhoto(world, *caster, p.pose.camera, p.pose.cam_from_world, look, po, i);
    photos.push_back(std::move(p));
  }
  NadirView view;
  view.width = view.height = 2048;
  view.gsd = 2.0 * FlightHalfExtent(poses, co, fo.center) / 2048;
  TrueOrthoOptions to;
  to.num_threads = threads;
  TrueOrthoReport rep;
  const auto t0 = std::chrono::steady_clock::now();
  const double c0 = CpuSeconds();
  RenderTrueOrtho(*caster, photos, view, to, &rep);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const double idle = (CpuSeconds() - c0) / threads;
  std::printf(
      "true ortho 2048x2048 of the demo flight (%d photos, gsd %.3f m, %d threads): wall "
      "%.2f s -> %.2f s on %d idle cores (target 10 s) %s\n",
      rep.num_photos, view.gsd, threads, wall, idle, threads, idle <= 10 ? "ok" : "OVER");
  std::printf("  pixels with data %.3f, %.2f photos/pixel, %lld occlusion rays (%lld occluded)\n",
              static_cast<double>(rep.num_with_data) / rep.num_pixels, rep.mean_blended,
              static_cast<long long>(rep.num_occlusion_rays),
              static_cast<long long>(rep.num_occluded));
  // The floor: one primary ray per pixel and one occlusion ray per blended
  // photo (~0.2 us each: Embree, coherent rays, one core), plus the projection
  // and bilinear sample per photo (~0.1 us).
  const double rays = rep.num_pixels + static_cast<double>(rep.num_occlusion_rays);
  const double floor_s = (rays * 2e-7 + rep.num_with_data * rep.mean_blended * 1e-7) / threads;
  std::printf("  floor: %.1f M rays -> %.2f s; measured is %.1fx the floor\n", rays / 1e6, floor_s,
              idle / floor_s);
}

// Wall seconds of `binary render --splats PLY --width S --height S --out PNG`
// as a child process (stdout and stderr to /dev/null); negative on failure.
double RenderProcessSeconds(const std::string& binary, const std::string& ply, int size,
                            const std::string& png, int threads) {
  const std::string s = std::to_string(size);
  std::vector<std::string> args = {
      binary,     "render", "-q",      "--threads", std::to_string(threads),
      "--splats", ply,      "--width", s,           "--height",
      s,          "--out",  png};
  std::vector<char*> argv;
  argv.reserve(args.size() + 1);
  for (std::string& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  const auto t0 = std::chrono::steady_clock::now();
  const pid_t pid = fork();
  if (pid == 0) {
    std::FILE* null = std::fopen("/dev/null", "w");
    if (null) {
      dup2(fileno(null), 1);
      dup2(fileno(null), 2);
    }
    execv(argv[0], argv.data());
    _exit(127);
  }
  int status = 0;
  waitpid(pid, &status, 0);
  const double t = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return WIFEXITED(status) && WEXITSTATUS(status) == 0 ? t : -1.0;
}

// Where the time of `geoalign render --splats` goes, in this process: the
// PLY read, the rasterizer's stages, the float-to-8-bit conversion and the
// PNG encode + atomic write (one run each, wall seconds).
void StageBreakdown(const std::string& ply, int size, const std::string& png, int threads) {
  using Clock = std::chrono::steady_clock;
  auto since = [](Clock::time_point t) {
    return std::chrono::duration<double>(Clock::now() - t).count();
  };
  auto t = Clock::now();
  const GaussianSplats s = ReadSplatsPly(ply);
  const double read_s = since(t);
  NadirView view;
  view.center = Eigen::Vector2d(50, 50);
  view.gsd = 100.0 / size;
  view.width = view.height = size;
  SplatRenderOptions options;
  options.num_threads = threads;
  RgbaImageF img;
  t = Clock::now();
  const SplatRenderReport rep = RenderSplats(s, view, options, &img);
  const double render_s = since(t);
  t = Clock::now();
  const ImageU8 rgba = ToRgbaU8(img);
  const double convert_s = since(t);
  t = Clock::now();
  WriteImageAtomic(png, rgba);
  const double write_s = since(t);
  std::printf(
      "  in-process stages: PLY read %.3f s | render %.3f s (project %.3f, sort %.3f, bin %.3f, "
      "composite %.3f) | to 8-bit %.3f s | PNG encode+write %.3f s\n",
      read_s, render_s, rep.preprocess_s, rep.sort_s, rep.binning_s, rep.composite_s, convert_s,
      write_s);
}

// `geoalign render` as a process on the clouds of BenchSplats written as PLY
// (SH 3, as a splatting reconstruction leaves them); the best of `repeat`
// runs, alternating with `compare` (another binary) when given.
void BenchRenderProcess(int n, int size, double target_s, int threads, int repeat,
                        const std::string& compare, const std::string& keep) {
  namespace fs = std::filesystem;
  const fs::path dir = keep.empty() ? fs::temp_directory_path() /
                                          ("geoalign_bench_render_" + std::to_string(getpid()))
                                    : fs::path(keep);
  fs::create_directories(dir);
  const std::string ply = (dir / ("splats_" + std::to_string(n) + ".ply")).string();
  const std::string png = (dir / ("render_" + std::to_string(n) + ".png")).string();
  if (keep.empty() || !fs::exists(ply)) WriteSplatsPly(ply, SiteSplats(n, 42));
  const double mb = static_cast<double>(fs::file_size(ply)) / 1e6;
  double best = 1e30, best_cmp = 1e30;
  for (int r = 0; r < repeat; ++r) {
    const double t = RenderProcessSeconds(GEOALIGN_BINARY, ply, size, png, threads);
    if (t >= 0) best = std::min(best, t);
    if (!compare.empty()) {
      const double c = RenderProcessSeconds(compare, ply, size, png, threads);
      if (c >= 0) best_cmp = std::min(best_cmp, c);
    }
  }
  std::printf(
      "process: geoalign render %d splats (%.0f MB PLY) at %dx%d: wall %.3f s (target %.1f s) %s\n",
      n, mb, size, size, best, target_s, best <= target_s ? "ok" : "OVER");
  if (!compare.empty()) {
    std::printf("  %s: wall %.3f s; this binary takes %.2fx its time\n", compare.c_str(), best_cmp,
                best / best_cmp);
  }
  StageBreakdown(ply, size, png, threads);
  if (keep.empty()) fs::remove_all(dir);
}

}  // namespace
}  // namespace geoalign

int main(int argc, char** argv) {
  // As the geoalign program does (core/huge_pages.h), so the figures are its.
  geoalign::RestartWithMallocTunables(argv);
  int threads = 2, repeat = 3;
  bool quick = false, dispatch = true, process = false;
  std::string compare, keep;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--threads") && i + 1 < argc)
      threads = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--repeat") && i + 1 < argc)
      repeat = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--quick"))
      quick = true;
    else if (!std::strcmp(argv[i], "--baseline"))
      dispatch = false;  // the x86-64 baseline compositor, not the AVX2 one
    else if (!std::strcmp(argv[i], "--process"))
      process = true;
    else if (!std::strcmp(argv[i], "--compare-binary") && i + 1 < argc)
      compare = argv[++i];
    else if (!std::strcmp(argv[i], "--keep") && i + 1 < argc)
      keep = argv[++i];
  }
  std::printf("render bench, load average %s\n", geoalign::LoadAverage().c_str());
  if (process) {
    geoalign::BenchRenderProcess(200000, 1024, 0.3, threads, repeat, compare, keep);
    if (!quick) geoalign::BenchRenderProcess(1000000, 2048, 1.0, threads, repeat, compare, keep);
    std::printf("load average after: %s\n", geoalign::LoadAverage().c_str());
    return 0;
  }
  geoalign::BenchSplats(200000, 1024, 0.3, threads, repeat, dispatch);
  if (!quick) geoalign::BenchSplats(1000000, 2048, 2.0, threads, repeat, dispatch);
  if (!quick) geoalign::BenchTrueOrtho(threads);
  std::printf("load average after: %s\n", geoalign::LoadAverage().c_str());
  return 0;
}
