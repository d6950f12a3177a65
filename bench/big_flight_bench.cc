// The big generated flight (issue 19): a `geoalign synth` survey of N photos
// (300 by default, 800x600 to keep it affordable on 2 cores) with noisy GPS
// and without, each through `geoalign run` end to end under /usr/bin/time -v.
// Prints per flight: the matcher COLMAP was given (chosen by size: spatial
// with GPS, sequential without), the time of each stage of `run` and of
// COLMAP's steps, the wall time and peak memory of the whole run, the share
// of photos registered, and the horizontal camera error against truth.json
// (median / p90 / max) with the median error estimate (sigma_m) and the share
// of cameras within twice theirs.
//
//   build/bench/bench_big_flight [--out DIR] [--gps noisy|none|both] [--num-images N]
//       [--width W] [--height H] [--geoalign BIN] [--reuse]
//
// --reuse keeps a survey already made in DIR and a run that finished (its
// time.log written), and only measures them again. The commands run at
// `nice -n 10`: the machine is shared.

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "bench/bench_util.h"
#include "core/json_io.h"
#include "georef/export.h"
#include "georef/geodesy.h"
#include "tests/shell_run.h"

namespace fs = std::filesystem;
using geoalign::Json;
using geoalign::bench::Stats;
using geoalign::bench::StatsOf;

namespace {

struct Args {
  fs::path out = "bench-output/big_flight";
  std::string gps = "both";
  int num_images = 300, width = 800, height = 600;
  std::string bin = GEOALIGN_BINARY;
  bool reuse = false;
};

std::string Q(const fs::path& p) { return "'" + p.string() + "'"; }

int Run(const std::string& cmd) { return geoalign::testing::RunShell(cmd).code; }

Json ReadIfPresent(const fs::path& p) {
  std::error_code ec;
  if (!fs::exists(p, ec)) return Json();
  try {
    return geoalign::ReadJsonFile(p);
  } catch (const std::exception&) {
    return Json();
  }
}

// "Maximum resident set size (kbytes): 123" and the wall clock of time -v.
struct TimeLog {
  double peak_mib = NAN, wall_s = NAN;
  int exit_status = -1;
};

TimeLog ReadTimeLog(const fs::path& p) {
  TimeLog t;
  std::ifstream in(p);
  for (std::string line; std::getline(in, line);) {
    const size_t colon = line.rfind(": ");
    if (colon == std::string::npos) continue;
    const std::string value = line.substr(colon + 2);
    if (line.find("Maximum resident set size") != std::string::npos) {
      t.peak_mib = std::stod(value) / 1024.0;
    } else if (line.find("Elapsed (wall clock) time") != std::string::npos) {
      double s = 0;  // h:mm:ss or m:ss.ss
      size_t at = 0;
      while (at <= value.size()) {
        const size_t next = value.find(':', at);
        s = s * 60 + std::stod(value.substr(at, next - at));
        if (next == std::string::npos) break;
        at = next + 1;
      }
      t.wall_s = s;
    } else if (line.find("Exit status") != std::string::npos) {
      t.exit_status = std::stoi(value);
    }
  }
  return t;
}

void Measure(const std::string& name, const fs::path& dir) {
  const fs::path ws = dir / "ws";
  const TimeLog t = ReadTimeLog(dir / "time.log");
  const Json rec = ReadIfPresent(ws / "reconstruct.json");
  const Json manifest = ReadIfPresent(ws / "manifest.json");
  const Json truth = geoalign::ReadJsonFile(dir / "survey" / "truth.json");
  std::printf("== %s: %zu photos; run exit %d, wall %.0f s, peak memory %.0f MiB\n", name.c_str(),
              truth["images"].size(), t.exit_status, t.wall_s, t.peak_mib);
  if (manifest.is_object()) {
    std::printf("   stages:");
    for (const Json& s : manifest.value("stages", Json::array())) {
      std::printf(" %s %.0f s (%s);", s.value("stage", "?").c_str(), s.value("time_s", 0.0),
                  s.value("status", "?").c_str());
    }
    std::printf("\n");
  }
  if (rec.is_object()) {
    const Json tm = rec.value("timings", Json::object());
    const int files = rec.value("num_files", 0), reg = rec.value("num_registered", 0);
    std::printf(
        "   reconstruct: matcher %s; COLMAP extract %.0f s, match %.0f s, map %.0f s (CPU %.0f "
        "s); registered %d / %d = %.1f%%, %d model(s), %d points\n",
        rec.value("matcher", "?").c_str(), tm.value("extract_s", NAN), tm.value("match_s", NAN),
        tm.value("map_s", NAN), tm.value("colmap_cpu_s", NAN), reg, files,
        files > 0 ? 100.0 * reg / files : NAN,
        static_cast<int>(rec.value("models", Json::array()).size()), rec.value("num_points", 0));
  }
  const fs::path csv = ws / "outputs" / "cameras.csv";
  std::error_code ec;
  if (!fs::exists(csv, ec)) {
    std::printf("   no cameras.csv: not georeferenced (see %s)\n", (dir / "run.log").c_str());
    return;
  }
  const geoalign::LocalEnu enu(truth["origin"]["lat"].get<double>(),
                               truth["origin"]["lon"].get<double>(), 0);
  std::vector<double> err, sigma;
  int within_2_sigma = 0;
  for (const geoalign::GeolocatedCamera& c : geoalign::ReadCamerasCsv(csv.string())) {
    for (const auto& tr : truth["images"]) {
      if (tr["name"] != c.image) continue;
      err.push_back((enu.EnuFromWgs84(c.lat, c.lon, 0) -
                     enu.EnuFromWgs84(tr["lat"].get<double>(), tr["lon"].get<double>(), 0))
                        .head<2>()
                        .norm());
      if (c.sigma_m > 0) sigma.push_back(c.sigma_m);
      within_2_sigma += c.sigma_m > 0 && err.back() <= 2.0 * c.sigma_m;
    }
  }
  const Stats e = StatsOf(err), s = StatsOf(sigma);
  std::printf(
      "   cameras georeferenced %zu / %zu = %.1f%%; horizontal error median %.2f m, p90 %.2f m, "
      "max %.2f m; sigma median %.2f m, %.0f%% within 2 sigma\n",
      e.n, truth["images"].size(), 100.0 * e.n / truth["images"].size(), e.median, e.p90, e.max,
      s.median, e.n > 0 ? 100.0 * within_2_sigma / static_cast<double>(e.n) : NAN);
}

}  // namespace

int main(int argc, char** argv) {
  Args a;
  for (int i = 1; i < argc; ++i) {
    const std::string s = argv[i];
    const bool more = i + 1 < argc;
    if (s == "--out" && more) {
      a.out = argv[++i];
    } else if (s == "--gps" && more) {
      a.gps = argv[++i];
    } else if (s == "--num-images" && more) {
      a.num_images = std::stoi(argv[++i]);
    } else if (s == "--width" && more) {
      a.width = std::stoi(argv[++i]);
    } else if (s == "--height" && more) {
      a.height = std::stoi(argv[++i]);
    } else if (s == "--geoalign" && more) {
      a.bin = argv[++i];
    } else if (s == "--reuse") {
      a.reuse = true;
    } else {
      std::fprintf(stderr,
                   "usage: %s [--out DIR] [--gps noisy|none|both] [--num-images N] [--width W] "
                   "[--height H] [--geoalign BIN] [--reuse]\n",
                   argv[0]);
      return 2;
    }
  }
  std::vector<std::string> modes;
  if (a.gps == "noisy" || a.gps == "both") modes.push_back("noisy");
  if (a.gps == "none" || a.gps == "both") modes.push_back("none");
  // The demo preset's grid at 100 m (front 75%, side 65%), its focal length
  // scaled to the width; 1 sample per pixel to keep the photos cheap.
  const double focal = 850.0 * a.width / 1000.0;
  for (const std::string& gps : modes) {
    const std::string name = std::to_string(a.num_images) + (gps == "none" ? "-nogps" : "-gps");
    const fs::path dir = a.out / name;
    if (!a.reuse || !fs::exists(dir / "survey" / "truth.json")) {
      fs::remove_all(dir);
      fs::create_directories(dir);
      const std::string synth = "nice -n 10 " + Q(a.bin) + " synth --out " + Q(dir / "survey") +
                                " --preset demo --num-images " + std::to_string(a.num_images) +
                                " --width " + std::to_string(a.width) + " --height " +
                                std::to_string(a.height) + " --focal " + std::to_string(focal) +
                                " --samples 1 --altitude-noise-m 0.4 --gps " + gps + " > " +
                                Q(dir / "synth.log") + " 2>&1";
      if (Run(synth) != 0) {
        std::printf("%s: synth failed (%s)\n", name.c_str(), (dir / "synth.log").c_str());
        continue;
      }
    }
    if (!a.reuse || !fs::exists(dir / "time.log")) {
      fs::remove_all(dir / "ws");
      Run("/usr/bin/time -v -o " + Q(dir / "time.log") + " nice -n 10 " + Q(a.bin) +
          " run --images " + Q(dir / "survey" / "images") + " --satellite " +
          Q(dir / "survey" / "satellite.tif") + " --out " + Q(dir / "ws") + " > " +
          Q(dir / "run.log") + " 2>&1");
    }
    Measure(name, dir);
    std::fflush(stdout);
  }
  return 0;
}
