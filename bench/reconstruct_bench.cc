// Time per COLMAP stage and for our own steps of `geoalign reconstruct`, on
// the brighton photos (../shared/data) and the synthetic demo survey, with our
// overhead beside COLMAP's time in percent.
//
//   bench_reconstruct [--only brighton|demo] [--work DIR]
#include <sys/wait.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <string>

#include "core/error.h"
#include "reconstruct/reconstruct.h"

namespace fs = std::filesystem;
using namespace geoalign;

namespace {

void Print(const char* name, const ReconstructReport& r) {
  std::printf("\n== %s: %zu photos, %zu registered, %d points, matcher %s\n", name,
              r.scan.images.size(), r.registered.size(), r.num_points,
              MatcherTypeName(r.matcher).c_str());
  std::printf("%-24s %10s %10s\n", "step", "wall s", "cpu s");
  for (const auto& s : r.stages) {
    std::printf("%-24s %10.2f %10.2f\n", ("colmap " + s.stage).c_str(), s.time_s, s.cpu_time_s);
  }
  std::printf("%-24s %10.2f %10.2f\n", "colmap total", r.colmap_time_s, r.colmap_cpu_time_s);
  std::printf("%-24s %10.3f\n", "ours: scan + exif", r.scan_time_s);
  std::printf("%-24s %10.3f\n", "ours: model i/o", r.model_io_time_s);
  std::printf("%-24s %10.3f\n", "ours: ground plane", r.ground_time_s);
  std::printf("%-24s %10.3f\n", "ours: gps prior", r.gps_time_s);
  const double ours = r.total_time_s - r.colmap_time_s;
  std::printf("%-24s %10.3f  (%.2f%% of COLMAP's time)\n", "ours: total", ours,
              r.colmap_time_s > 0 ? 100.0 * ours / r.colmap_time_s : 0.0);
  std::printf("%-24s %10.2f  (2-core estimate from CPU: %.1f s)\n", "total", r.total_time_s,
              r.colmap_cpu_time_s / 2.0 + ours);
  std::printf("level: %d of %d points on the ground plane, rms %.4g (threshold %.4g)\n",
              r.ground.num_inliers, r.ground.num_points, r.ground.rms_residual, r.ground.threshold);
  if (r.gps_prior && r.gps_prior->success) {
    std::printf("gps prior: scale %.5f m/unit, heading %.1f deg, rms %.2f m, %d/%d inliers\n",
                r.gps_prior->scale, r.gps_prior->heading_deg, r.gps_prior->rms_residual_m,
                r.gps_prior->num_inliers, r.gps_prior->num_cameras);
  }
}

}  // namespace

int main(int argc, char** argv) {
  std::string only;
  fs::path work = fs::temp_directory_path() / "geoalign_reconstruct_bench";
  for (int i = 1; i + 1 < argc; ++i) {
    if (std::strcmp(argv[i], "--only") == 0) only = argv[i + 1];
    if (std::strcmp(argv[i], "--work") == 0) work = argv[i + 1];
  }
  fs::create_directories(work);
  try {
    const fs::path brighton = fs::path(GEOALIGN_SHARED_DATA_DIR) / "brighton_beach" / "images";
    if (only.empty() || only == "brighton") {
      if (fs::is_directory(brighton)) {
        Print("brighton (18 DJI photos 4000x2250)",
              RunReconstruction(ReconstructOptions(), brighton, work / "brighton"));
      } else {
        std::printf("brighton: skipped (no %s)\n", brighton.c_str());
      }
    }
    if (only.empty() || only == "demo") {
      const fs::path survey = work / "demo_survey";
      if (!fs::exists(survey / "truth.json")) {
        const std::string cmd = std::string(GEOALIGN_BINARY) +
                                " synth --preset demo --quiet --out '" + survey.string() + "'";
        const int status = std::system(cmd.c_str());
        if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
          std::printf("demo: geoalign synth failed\n");
          return 1;
        }
      }
      Print("demo survey (geoalign synth --preset demo)",
            RunReconstruction(ReconstructOptions(), survey / "images", work / "demo"));
    }
  } catch (const Error& e) {
    std::printf("error: %s\n", e.what());
    return static_cast<int>(e.code());
  }
  return 0;
}
