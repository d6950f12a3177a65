// Batch throughput (issue 19): the flights per hour of `geoalign batch
// --jobs 2` against `--jobs 1` on this machine, on four copies of the `test`
// synth flight (the same work each), and optionally the same batch on Slurm
// (--slurm: needs a cluster, e.g. scripts/slurm-local.sh start). Each batch
// runs into a fresh folder, so every flight is reconstructed from scratch.
//
//   build/bench/bench_batch [--out DIR] [--flights N] [--slurm] [--geoalign BIN]

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <string>

#include "core/json_io.h"
#include "tests/shell_run.h"

namespace fs = std::filesystem;
using geoalign::Json;

namespace {

std::string Q(const fs::path& p) { return "'" + p.string() + "'"; }

struct Timed {
  int code = -1;
  double seconds = 0;
  int ok = 0;
};

Timed RunBatch(const std::string& geoalign, const fs::path& survey, const fs::path& out,
               const std::string& flags) {
  fs::remove_all(out);
  const auto t0 = std::chrono::steady_clock::now();
  const auto r = geoalign::testing::RunShell(
      geoalign + " batch -q --survey " + Q(survey) + " --satellite " +
      Q(survey.parent_path() / "synth" / "satellite.tif") + " --out " + Q(out) + " " + flags);
  Timed t;
  t.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  t.code = r.code;
  if (fs::exists(out / "summary.json")) {
    const Json summary = geoalign::ReadJsonFile(out / "summary.json");
    for (const auto& f : summary["flights"]) {
      t.ok += f["status"] == "ok";
    }
  }
  return t;
}

}  // namespace

int main(int argc, char** argv) {
  fs::path root = fs::temp_directory_path() / "geoalign-bench-batch";
  std::string geoalign = GEOALIGN_BINARY;
  int flights = 4;
  bool slurm = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--out" && i + 1 < argc) root = argv[++i];
    if (a == "--flights" && i + 1 < argc) flights = std::stoi(argv[++i]);
    if (a == "--geoalign" && i + 1 < argc) geoalign = argv[++i];
    if (a == "--slurm") slurm = true;
  }
  fs::create_directories(root);
  if (!fs::exists(root / "synth" / "satellite.tif") &&
      geoalign::testing::RunShell(geoalign + " synth -q --preset test --out " + Q(root / "synth"))
              .code != 0) {
    std::fprintf(stderr, "synth failed\n");
    return 1;
  }
  const fs::path survey = root / "survey";
  fs::remove_all(survey);
  for (int i = 0; i < flights; ++i) {
    fs::create_directories(survey);
    fs::create_directory_symlink(root / "synth" / "images",
                                 survey / ("flight_" + std::to_string(i)));
  }
  std::printf("%d flights of the test preset (%s)\n", flights, geoalign.c_str());
  std::printf("%-28s %8s %6s %12s %8s\n", "batch", "wall_s", "ok", "flights/h", "speedup");
  double base = 0;
  struct Case {
    const char* name;
    std::string flags;
  };
  std::vector<Case> cases = {{"local --jobs 1", "--jobs 1"}, {"local --jobs 2", "--jobs 2"}};
  if (slurm) cases.push_back({"slurm --slurm-cpus 1", "--engine slurm --slurm-cpus 1"});
  for (const Case& c : cases) {
    const fs::path out = root / ("out_" + std::to_string(&c - cases.data()));
    const Timed t = RunBatch(geoalign, survey, out, c.flags);
    const double per_hour = 3600.0 * flights / t.seconds;
    if (base == 0) base = per_hour;
    std::printf("%-28s %8.1f %3d/%-2d %12.1f %7.2fx%s\n", c.name, t.seconds, t.ok, flights,
                per_hour, per_hour / base, t.code == 0 ? "" : "  (exit code != 0)");
    std::fflush(stdout);
  }
  return 0;
}
