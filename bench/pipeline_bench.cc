// End-to-end benchmark (issue 8): `geoalign synth` flights over the real
// rasters of ../shared/data (draped as the ground) and over the procedural
// world, with noisy GPS and with none, grid and orbit; each one through
// `geoalign run`. Prints per flight: photos georeferenced, median / p90 / max
// horizontal camera error (m) against truth.json, the same for the EXIF GPS
// alone, where the camera error comes from (tilt: degrees between the
// georeference's up and that of the best similarity of the reconstructed
// cameras onto the true ones; ground m: how far apart the two put the ground
// under the flight's centre; spread %: how much wider the model's cameras
// spread than its ground, against the truth (synth/model_truth), and corr %:
// what georef took out of it with the GPS), the error bars (median sigma_m of cameras.csv
// and the share of cameras within 2 sigma of the truth, which should be
// 90-98%), and the time. The flights span 80-300 m above ground, grids and
// oblique orbits, flat and sloping ground (up to 8%), GPS with drifting
// altitudes and none.
//
//   build/bench/bench_pipeline [--out DIR] [--only NAME[,NAME...]] [--geoalign BIN] [--reuse]
//                              [--seed S]
//
// --geoalign runs another geoalign binary (default: the one built beside this
// bench), e.g. a frozen copy while the build tree is being rebuilt.
// --reuse keeps a flight's survey and workspace from an earlier run in DIR and
// runs render, register, georef and export again on the same model (the
// manifest forgets those stages; reconstruct is skipped when up to date), so a
// change to any of them is measured without COLMAP's run-to-run noise.
// --seed S gives the k-th flight of the list synth's seed S + k (default:
// synth's own seed for every flight, so every flight shares one draw of the
// photos' attitude and altitude noise, and an error that follows that draw
// repeats on every flight).

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "bench/bench_util.h"
#include "core/json_io.h"
#include "core/umeyama.h"
#include "georef/export.h"
#include "georef/geodesy.h"
#include "georef/georef.h"
#include "pipeline/manifest.h"
#include "reconstruct/colmap_model.h"
#include "reconstruct/workspace.h"
#include "synth/model_truth.h"
#include "tests/shell_run.h"

namespace fs = std::filesystem;
using geoalign::Json;
using geoalign::bench::Stats;
using geoalign::bench::StatsOf;

namespace {

struct FlightSpec {
  std::string name;
  std::string args;  // for `geoalign synth`
  // A name ending in "-dem": `run --dem` the survey's dem.tif (ellipsoidal heights).
  bool WithDem() const { return name.size() > 4 && name.compare(name.size() - 4, 4, "-dem") == 0; }
};

int Run(const std::string& cmd, std::string* out = nullptr) {
  const geoalign::testing::ShellResult r = geoalign::testing::RunShell(cmd);
  if (out) *out = r.out;
  return r.code;
}

// Where the error of the cameras comes from: the best similarity of the
// reconstructed (levelled) cameras onto the true ones against the
// georeference. tilt_deg: the angle between the levelled up of the two;
// ground_m: how far apart they put the ground under the flight's centre.
struct Decomposition {
  double tilt_deg = NAN, ground_m = NAN;
  // The model's cameras spread over its ground against the truth
  // (synth/model_truth), and what georef took out of it, in percent.
  double spread_pct = NAN, correction_pct = NAN;
  // The registration's ground scale (georef's model-to-CRS scale) against the
  // model's points' true scale, in percent: > 0 when it makes the ground too big.
  double ground_scale_pct = NAN;
};

Decomposition Decompose(const fs::path& ws, const Json& truth) {
  Decomposition d;
  try {
    const geoalign::LeveledWorkspace lw = geoalign::LoadLeveledWorkspace(ws);
    const geoalign::GeorefResult g = geoalign::ReadGeorefJson((ws / "georef.json").string());
    const geoalign::Sim3 crs_from_leveled = g.crs_from_model * g.leveled_from_model.Inverse();
    std::vector<Eigen::Vector3d> src, dst;
    for (const auto& im : lw.images) {
      for (const auto& t : truth["images"]) {
        if (t["name"] != im.name) continue;
        src.push_back(im.cam_from_world.Inverse().translation);
        dst.push_back(Eigen::Vector3d(t["center_crs"][0].get<double>(),
                                      t["center_crs"][1].get<double>(),
                                      t["center_crs"][2].get<double>()));
      }
    }
    const auto best = geoalign::EstimateSim3Umeyama(src, dst);
    if (!best) return d;
    const Eigen::Vector3d up_geo = crs_from_leveled.rotation * Eigen::Vector3d::UnitZ();
    const Eigen::Vector3d up_best = best->rotation * Eigen::Vector3d::UnitZ();
    d.tilt_deg = geoalign::DegFromRad(std::acos(std::clamp(up_geo.dot(up_best), -1.0, 1.0)));
    const Json& o = truth["origin"];
    const Eigen::Vector3d ground(
        o["easting"].get<double>() + truth["flight"]["center_world"][0].get<double>(),
        o["northing"].get<double>() + truth["flight"]["center_world"][1].get<double>(),
        truth["vertical_datum"]["ground_height_at_origin_m"].get<double>());
    const Eigen::Vector3d p = best->Inverse() * ground;
    d.ground_m = (crs_from_leveled * p - ground).head<2>().norm();
    d.correction_pct = 100.0 * g.uncertainty.camera_spread_correction_rel;
    const geoalign::ModelAgainstTruth against =
        geoalign::CompareModelWithTruth(geoalign::ReadColmapModel(ws / "model"), truth);
    d.spread_pct = 100.0 * against.spread_error_rel;
    // truth.json's world is in the CRS's grid metres, as crs_from_model is.
    d.ground_scale_pct = 100.0 * (g.crs_from_model.scale / against.point_scale - 1.0);
  } catch (const std::exception&) {
  }
  return d;
}

double Horizontal(const geoalign::LocalEnu& enu, double lat_a, double lon_a, double lat_b,
                  double lon_b) {
  return (enu.EnuFromWgs84(lat_a, lon_a, 0) - enu.EnuFromWgs84(lat_b, lon_b, 0)).head<2>().norm();
}

}  // namespace

int main(int argc, char** argv) {
  fs::path out = "bench-output/pipeline";
  std::string only;
  std::string bin = GEOALIGN_BINARY;
  bool reuse = false;
  long seed = -1;  // synth's own
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--out" && i + 1 < argc)
      out = argv[++i];
    else if (a == "--only" && i + 1 < argc)
      only = argv[++i];
    else if (a == "--geoalign" && i + 1 < argc)
      bin = argv[++i];
    else if (a == "--reuse")
      reuse = true;
    else if (a == "--seed" && i + 1 < argc)
      seed = std::stol(argv[++i]);
    else {
      std::fprintf(
          stderr, "usage: %s [--out DIR] [--only NAME,...] [--geoalign BIN] [--reuse] [--seed S]\n",
          argv[0]);
      return 2;
    }
  }
  const fs::path data = GEOALIGN_SHARED_DATA_DIR;
  const std::string colorado = (data / "sat_colorado_z18" / "colorado_z18.tif").string();
  const std::string turku = (data / "sat_turku" / "sat_map_02.tif").string();
  const std::string base = "--preset test --satellite-gsd 0.5";
  // Real altitude holds scatter by decimetres (the generated flights would
  // otherwise be exactly level).
  const std::string hold = " --altitude-noise-m 0.4";
  const std::string drift = " --gps noisy --gps-altitude-drift-m 2";
  const std::string small = "--preset test --satellite-gsd 0.5 --satellite-extent 12" + hold;
  const std::string coarse = "--preset test --satellite-gsd 1.0 --satellite-extent 6" + hold;
  std::vector<FlightSpec> flights = {
      {"h150-grid-slope6-gpsdrift", base + hold + drift + " --altitude 150 --slope-percent 6"},
      {"h300-grid-slope5-gpsdrift",
       base + hold + drift + " --altitude 300 --slope-percent 5 --slope-azimuth-deg 120"},
      {"h200-grid-slope6-dji",
       base + hold + " --gps noisy --xmp dji --altitude 200 --slope-percent 6"},
      {"h300-grid-slope8-nogps", base + hold + " --gps none --altitude 300 --slope-percent 8"},
      {"h270-orbit-slope5-nogps", base + hold +
                                      " --gps none --flight orbit --num-images 20 --tilt-deg 25 "
                                      "--altitude 270 --slope-percent 5 --slope-azimuth-deg 60"},
      {"h80-orbit-slope8-nogps", base + hold +
                                     " --gps none --flight orbit --num-images 16 --tilt-deg 30 "
                                     "--altitude 80 --slope-percent 8"},
      {"procedural-grid-gps", base + " --gps noisy"},
      {"procedural-grid-nogps", base + " --gps none"},
      {"procedural-orbit-gps", base + " --flight orbit --num-images 16 --tilt-deg 30 --gps noisy"},
      {"colorado-grid-gps", base + " --gps noisy --texture '" + colorado + "'"},
      {"colorado-grid-nogps", base + " --gps none --texture '" + colorado + "'"},
      {"turku-grid-nogps", base + " --gps none --texture '" + turku + "'"},
      // The DEM as a gravity cue: the high flights again with --dem.
      {"h300-grid-slope8-nogps-dem", base + hold + " --gps none --altitude 300 --slope-percent 8"},
      {"h150-grid-slope6-nogps-dem", base + hold + " --gps none --altitude 150 --slope-percent 6"},
      {"h270-orbit-slope5-nogps-dem",
       base + hold +
           " --gps none --flight orbit --num-images 20 --tilt-deg 25 --altitude 270 "
           "--slope-percent 5 --slope-azimuth-deg 60"},
      // Small flights over coarse imagery: footprints of 100-300 satellite pixels.
      {"fp130-h40-n9-sat05-nogps", small + " --altitude 40 --num-images 9 --gps none"},
      {"fp130-h40-n9-sat05-gps", small + " --altitude 40 --num-images 9 --gps noisy"},
      {"fp150-h80-sat10-nogps", coarse + " --gps none"},
      {"fp150-h80-sat10-gps", coarse + " --gps noisy"},
      {"fp200-h60-n12-sat05-nogps", small + " --altitude 60 --num-images 12 --gps none"},
      {"fp250-h80-sat06-slope5-nogps",
       "--preset test --satellite-gsd 0.6" + hold + " --gps none --slope-percent 5"},
      {"fp140-colorado-h40-n9-nogps",
       small + " --altitude 40 --num-images 9 --gps none --texture '" + colorado + "'"},
      {"fp150-turku-sat10-nogps", coarse + " --gps none --texture '" + turku + "'"},
  };
  std::printf("%-29s %9s %8s %7s %7s | %8s %7s | %6s %8s %8s %6s %7s | %7s %6s | %7s %6s | %6s\n",
              "flight", "georef'd", "median", "p90", "max", "GPS med", "GPS p90", "tilt",
              "ground m", "spread %", "corr %", "gscale%", "sigma", "in 2s", "status", "time",
              "fp px");
  std::vector<double> all_ratio;
  int failures = 0;
  for (const auto& f : flights) {
    if (!only.empty() && ("," + only + ",").find("," + f.name + ",") == std::string::npos) continue;
    if (f.args.find("--texture") != std::string::npos && !fs::exists(data)) {
      std::printf("%-24s skipped: %s is absent\n", f.name.c_str(), data.c_str());
      continue;
    }
    const fs::path dir = out / f.name;
    std::string log;
    if (reuse && fs::exists(dir / "ws" / "model_leveled") && fs::exists(dir / "survey")) {
      geoalign::Manifest manifest(dir / "ws");
      for (const char* stage : {"export", "georef", "register", "render"}) manifest.Forget(stage);
    } else {
      fs::remove_all(dir);
      fs::create_directories(dir);
      const std::string seed_arg =
          seed < 0 ? std::string()
                   : " --seed " + std::to_string(seed + static_cast<long>(&f - flights.data()));
      if (Run(bin + " synth --out '" + (dir / "survey").string() + "' " + f.args + seed_arg,
              &log) != 0) {
        std::printf("%-24s synth failed: %s\n", f.name.c_str(), log.c_str());
        ++failures;
        continue;
      }
    }
    const auto t0 = std::chrono::steady_clock::now();
    const int code = Run(bin + " run --images '" + (dir / "survey" / "images").string() +
                             "' --satellite '" + (dir / "survey" / "satellite.tif").string() +
                             "' --out '" + (dir / "ws").string() + "'" +
                             (f.WithDem() ? " --dem '" + (dir / "survey" / "dem.tif").string() +
                                                "' --dem-vertical ellipsoid"
                                          : std::string()),
                         &log);
    const double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const Json truth = geoalign::ReadJsonFile(dir / "survey" / "truth.json");
    const geoalign::LocalEnu enu(truth["origin"]["lat"].get<double>(),
                                 truth["origin"]["lon"].get<double>(), 0);
    std::vector<double> err, gps_err, sigma, ratio;
    for (const auto& t : truth["images"]) {
      const Json& g = t["exif_gps"];
      if (g.is_object() && g.contains("lat")) {
        gps_err.push_back(Horizontal(enu, g["lat"].get<double>(), g["lon"].get<double>(),
                                     t["lat"].get<double>(), t["lon"].get<double>()));
      }
    }
    const fs::path cameras_csv = dir / "ws" / "outputs" / "cameras.csv";
    std::vector<geoalign::GeolocatedCamera> cameras;
    if (code == 0) cameras = geoalign::ReadCamerasCsv(cameras_csv.string());
    for (const geoalign::GeolocatedCamera& c : cameras) {
      for (const auto& t : truth["images"]) {
        if (t["name"] != c.image) continue;
        err.push_back(
            Horizontal(enu, c.lat, c.lon, t["lat"].get<double>(), t["lon"].get<double>()));
        if (c.sigma_m > 0) {
          sigma.push_back(c.sigma_m);
          ratio.push_back(err.back() / std::max(1e-9, sigma.back()));
          all_ratio.push_back(ratio.back());
        }
      }
    }
    const Stats s = StatsOf(err), g = StatsOf(gps_err), sg = StatsOf(sigma);
    const double within =
        ratio.empty() ? NAN : 100.0 * std::count_if(ratio.begin(), ratio.end(), [](double r) {
                                return r <= 2.0;
                              }) / ratio.size();
    const Decomposition why = code == 0 ? Decompose(dir / "ws", truth) : Decomposition{};
    const std::string status =
        code == 0 ? "ok" : (code == 4 ? "rejected" : "failed(" + std::to_string(code) + ")");
    // The flight's footprint in satellite pixels (its side, from the truth).
    const double footprint_px = 2 * truth["flight"]["half_extent_m"].get<double>() /
                                truth["satellite"]["gsd_m"].get<double>();
    std::printf(
        "%-29s %4zu/%-4zu %8.2f %7.2f %7.2f | %8.2f %7.2f | %6.2f %8.2f %8.2f %6.2f %7.3f | %7.2f "
        "%5.0f%% "
        "| %7s %5.0fs | %6.0f\n",
        f.name.c_str(), s.n, truth["images"].size(), s.median, s.p90, s.max, g.median, g.p90,
        why.tilt_deg, why.ground_m, why.spread_pct, why.correction_pct, why.ground_scale_pct,
        sg.median, within, status.c_str(), dt, footprint_px);
    std::fflush(stdout);
    failures += code != 0;
  }
  const double all_within =
      all_ratio.empty() ? NAN
                        : 100.0 * std::count_if(all_ratio.begin(), all_ratio.end(), [](double r) {
                            return r <= 2.0;
                          }) / all_ratio.size();
  std::printf("summary: %d flight(s) not georeferenced; %zu cameras, %.0f%% within 2 sigma\n",
              failures, all_ratio.size(), all_within);
  return 0;
}
