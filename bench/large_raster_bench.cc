// Registration against a wide raster: memory and time of `geoalign register`
// on a 20000 x 20000 GeoTIFF (issue 6: "registers within 2 GB of memory").
//
// The raster is the Colorado image resampled to --size pixels (gdal_translate,
// tiled, DEFLATE), once without and once with overviews (gdaladdo). Queries
// of 1024 x 1024 are cut out of it at known truth (random rotation, 1.5-3
// satellite px per query px; --scale A B for others) and registered by the geoalign binary in a
// child process, with no hints and with a GNSS-like prior; the child's peak resident memory comes
// from wait4(). Prints one row per run and a summary line.
//
//   bench_large_raster [--size 20000] [--cases 3] [--seed 1] [--scale 1.5 3] [--keep DIR]
#include <fcntl.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/image.h"
#include "core/json_io.h"
#include "core/transforms.h"
#include "georef/raster.h"
#include "register/image_util.h"

using namespace geoalign;
namespace fs = std::filesystem;

namespace {

std::string Q(const fs::path& p) { return "'" + p.string() + "'"; }

bool Shell(const std::string& cmd) {
  std::fflush(stdout);
  return std::system(cmd.c_str()) == 0;
}

struct ChildRun {
  int exit_code = -1;
  double wall_s = 0;
  double max_rss_mb = 0;
};

// Runs argv (argv[0] = the program) with stdout and stderr to /dev/null.
ChildRun RunChild(const std::vector<std::string>& args) {
  ChildRun out;
  std::vector<char*> argv;
  argv.reserve(args.size() + 1);
  for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  std::fflush(stdout);
  const auto t0 = std::chrono::steady_clock::now();
  const pid_t pid = fork();
  if (pid == 0) {
    const int devnull = open("/dev/null", O_WRONLY);
    dup2(devnull, 1);
    dup2(devnull, 2);
    execv(argv[0], argv.data());
    _exit(127);
  }
  int status = 0;
  rusage ru{};
  if (pid < 0 || wait4(pid, &status, 0, &ru) < 0) return out;
  out.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  out.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  out.max_rss_mb = ru.ru_maxrss / 1024.0;  // kilobytes on Linux
  return out;
}

struct Case {
  cv::Mat query;
  Sim2 truth;  // satellite (full-resolution pixels) <- query pixels
  double rotation_deg = 0;
};

// A query_px square cut out of the raster around a random centre, rotated.
Case CutQuery(const GeoRaster& r, int query_px, double min_scale, double max_scale,
              std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(0, 1);
  Case c;
  const double s =
      min_scale * std::pow(max_scale / min_scale, u(rng));  // satellite px per query px
  c.rotation_deg = 360 * u(rng);
  const int border = static_cast<int>(std::ceil(query_px * s));
  const Eigen::Vector2d centre(border + (r.Width() - 2 * border) * u(rng),
                               border + (r.Height() - 2 * border) * u(rng));
  // The window: 1.5 x the query's side (room for any rotation), read at ~s.
  const int out_px = static_cast<int>(std::ceil(1.5 * query_px));
  const int win_px = static_cast<int>(std::ceil(out_px * s));
  const int x0 = static_cast<int>(std::lround(centre.x() - win_px / 2.0));
  const int y0 = static_cast<int>(std::lround(centre.y() - win_px / 2.0));
  const RasterWindow w = r.Read(x0, y0, win_px, win_px, out_px, out_px);
  const double f = static_cast<double>(win_px) / out_px;
  const Sim2 sat_from_win(f, 0, Eigen::Vector2d(x0 + 0.5 * f - 0.5, y0 + 0.5 * f - 0.5));
  // win <- query: a rotation about the two centres.
  Sim2 win_from_query(1.0, RadFromDeg(c.rotation_deg), Eigen::Vector2d::Zero());
  const Eigen::Vector2d cq((query_px - 1) / 2.0, (query_px - 1) / 2.0),
      cw((out_px - 1) / 2.0, (out_px - 1) / 2.0);
  win_from_query.translation = cw - win_from_query * cq;
  const Eigen::Matrix<double, 2, 3> m = win_from_query.ToMatrix2x3();
  cv::Mat m_cv(2, 3, CV_64F);
  for (int i = 0; i < 2; ++i)
    for (int j = 0; j < 3; ++j) m_cv.at<double>(i, j) = m(i, j);
  cv::warpAffine(MatFromImageU8(w.image), c.query, m_cv, cv::Size(query_px, query_px),
                 cv::INTER_LINEAR | cv::WARP_INVERSE_MAP, cv::BORDER_REFLECT);
  c.truth = sat_from_win * win_from_query;
  return c;
}

double Median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

}  // namespace

int main(int argc, char** argv) {
  int size = 20000, cases = 3, query_px = 1024;
  double min_scale = 1.5, max_scale = 3;
  uint64_t seed = 1;
  std::string keep;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> std::string {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "error: %s needs a value\n", a.c_str());
        std::exit(2);
      }
      return argv[++i];
    };
    if (a == "--size")
      size = std::stoi(next());
    else if (a == "--cases")
      cases = std::stoi(next());
    else if (a == "--seed")
      seed = std::stoull(next());
    else if (a == "--keep")
      keep = next();
    else if (a == "--scale")
      min_scale = std::stod(next()), max_scale = std::stod(next());
    else {
      std::fprintf(stderr, "error: unknown flag %s\n", a.c_str());
      return 2;
    }
  }
  const fs::path colorado =
      fs::path(GEOALIGN_SHARED_DATA_DIR) / "sat_colorado_z18/colorado_z18.tif";
  if (!fs::exists(colorado)) {
    std::fprintf(stderr, "error: no shared data at %s\n", colorado.c_str());
    return 3;
  }
  const fs::path dir = keep.empty() ? fs::temp_directory_path() /
                                          ("geoalign_bench_large_" + std::to_string(getpid()))
                                    : fs::path(keep);
  fs::create_directories(dir);
  const fs::path plain = dir / "wide.tif", with_ovr = dir / "wide_overviews.tif";
  std::printf(
      "bench_large_raster: %d x %d raster from %s, %d cases of %d px at %.2f-%.2f satellite px per "
      "query px, seed %llu, in %s\n",
      size, size, colorado.filename().c_str(), cases, query_px, min_scale, max_scale,
      static_cast<unsigned long long>(seed), dir.c_str());
  if (!fs::exists(plain) &&
      !Shell("gdal_translate -q -r bilinear -outsize " + std::to_string(size) + " " +
             std::to_string(size) + " -co TILED=YES -co COMPRESS=DEFLATE -co BIGTIFF=IF_SAFER " +
             Q(colorado) + " " + Q(plain))) {
    std::fprintf(stderr, "error: gdal_translate failed\n");
    return 1;
  }
  if (!fs::exists(with_ovr)) {
    fs::copy_file(plain, with_ovr);
    if (!Shell("gdaladdo -q -r average --config COMPRESS_OVERVIEW DEFLATE " + Q(with_ovr) +
               " 2 4 8 16 32 64")) {
      std::fprintf(stderr, "error: gdaladdo failed\n");
      return 1;
    }
  }
  const auto raster = GeoRaster::Open(plain.string());
  std::mt19937_64 rng(seed);
  std::vector<Case> all;
  for (int k = 0; k < cases; ++k) {
    all.push_back(CutQuery(*raster, query_px, min_scale, max_scale, rng));
    cv::imwrite((dir / ("query_" + std::to_string(k) + ".png")).string(), all.back().query);
  }
  const Eigen::Vector2d qc((query_px - 1) / 2.0, (query_px - 1) / 2.0);
  std::printf("%-10s %-6s %4s %7s %6s | %-8s %9s %7s %7s %7s %8s\n", "raster", "hints", "case",
              "rot", "scale", "status", "centre px", "rot deg", "scale %", "wall s", "peak MB");
  double peak = 0;
  int right = 0, runs = 0;
  std::vector<double> walls[2][2];
  for (int ovr = 0; ovr < 2; ++ovr) {
    const fs::path sat = ovr ? with_ovr : plain;
    for (int prior = 0; prior < 2; ++prior) {
      for (int k = 0; k < cases; ++k) {
        const Case& c = all[k];
        const fs::path out = dir / ("reg_" + std::to_string(ovr) + std::to_string(prior) +
                                    std::to_string(k) + ".json");
        std::vector<std::string> args = {GEOALIGN_BINARY,
                                         "register",
                                         "-q",
                                         "--query",
                                         (dir / ("query_" + std::to_string(k) + ".png")).string(),
                                         "--satellite",
                                         sat.string(),
                                         "--out",
                                         out.string()};
        if (prior) {
          // A fix 20 m off in a random direction, trusted to 60 m.
          std::uniform_real_distribution<double> u(0, 2 * M_PI);
          const double a = u(rng);
          const Eigen::Vector2d centre = c.truth * qc;
          const double gsd = raster->GroundGsdAt(centre);
          const LatLon ll = raster->Wgs84FromPixel(
              centre + 20.0 / gsd * Eigen::Vector2d(std::cos(a), std::sin(a)));
          for (const std::string& s :
               {std::string("--prior-lat"), std::to_string(ll.lat), std::string("--prior-lon"),
                std::to_string(ll.lon), std::string("--prior-radius-m"), std::string("60")}) {
            args.push_back(s);
          }
        }
        const ChildRun run = RunChild(args);
        ++runs;
        peak = std::max(peak, run.max_rss_mb);
        walls[ovr][prior].push_back(run.wall_s);
        std::string status = run.exit_code == 0   ? "ok"
                             : run.exit_code == 4 ? "rejected"
                                                  : "exit " + std::to_string(run.exit_code);
        double de = -1, dr = -1, ds = -1;
        if (run.exit_code == 0) {
          const Json reg = ReadJsonFile(out);
          Eigen::Matrix<double, 2, 3> m;
          for (int i = 0; i < 2; ++i)
            for (int j = 0; j < 3; ++j) m(i, j) = reg["satellite_from_query"][i][j].get<double>();
          const Sim2 found = Sim2::FromMatrix(m, 1e-3);
          de = (found * qc - c.truth * qc).norm();
          dr = std::abs(WrapDegrees180(DegFromRad(found.angle_rad - c.truth.angle_rad)));
          ds = 100 * std::abs(found.scale / c.truth.scale - 1);
          const bool good = de <= 3 && dr <= 2 && ds <= 3;
          right += good;
          if (!good) status = "WRONG";
        }
        std::printf("%-10s %-6s %4d %7.1f %6.3f | %-8s %9.2f %7.2f %7.2f %7.1f %8.0f\n",
                    ovr ? "overviews" : "plain", prior ? "prior" : "none", k, c.rotation_deg,
                    c.truth.scale, status.c_str(), de, dr, ds, run.wall_s, run.max_rss_mb);
      }
    }
  }
  std::printf(
      "SUMMARY %d/%d right; peak resident %.0f MB; median wall s: plain %.1f (prior %.1f), "
      "overviews %.1f (prior %.1f)\n",
      right, runs, peak, Median(walls[0][0]), Median(walls[0][1]), Median(walls[1][0]),
      Median(walls[1][1]));
  if (keep.empty()) fs::remove_all(dir);
  return 0;
}
