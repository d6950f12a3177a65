// Splats end to end (issue 21): a `geoalign synth` survey with its world as
// splats (--splat-spacing), placed in the reconstruction's model frame
// through its cameras' fit to the truth (synth/splats.h), as a trainer run
// on the workspace would give them. Then `run` twice on the same
// reconstruction: the true orthophoto's route (the default) and `--splats`.
// Prints per route: photos georeferenced, median / p90 / max horizontal
// camera error (m) against truth.json and the time of the render..export
// stages; the ratio of the two medians; and how outputs/splats_geo.ply
// rendered in the output CRS (north-up, at the georeference's ground GSD)
// agrees with the georeferenced orthophotos (ortho.tif: WS/nadir.png at
// OrthoGeoTransform): PSNR (dB) and mean absolute difference (grey levels)
// over the pixels both cover, against the splat route's and the true-ortho
// route's.
//
//   build/bench/bench_splats [--out DIR] [--preset NAME] [--spacing M] [--geoalign BIN]

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "core/json_io.h"
#include "core/nadir_view.h"
#include "core/ply_io.h"
#include "georef/export.h"
#include "georef/geodesy.h"
#include "georef/georef.h"
#include "render/splat_rasterizer.h"
#include "synth/splats.h"
#include "tests/shell_run.h"

namespace fs = std::filesystem;
using geoalign::Json;

namespace {

int Run(const std::string& cmd, std::string* out) {
  const geoalign::testing::ShellResult r = geoalign::testing::RunShell(cmd);
  *out = r.out;
  return r.code;
}

std::string Q(const fs::path& p) { return "'" + p.string() + "'"; }

struct Route {
  std::string name;
  int code = -1;
  std::vector<double> errors;  // sorted
  double time_s = 0;
  double Median() const { return errors.empty() ? NAN : errors[errors.size() / 2]; }
  double P90() const {
    return errors.empty()
               ? NAN
               : errors[std::min(errors.size() - 1, static_cast<size_t>(0.9 * errors.size()))];
  }
};

std::vector<double> CameraErrors(const fs::path& csv, const Json& truth) {
  const geoalign::LocalEnu enu(truth["origin"]["lat"].get<double>(),
                               truth["origin"]["lon"].get<double>(), 0);
  std::vector<double> errors;
  std::ifstream in(csv);
  std::string line;
  std::getline(in, line);
  while (std::getline(in, line)) {
    std::stringstream ss(line);
    std::string name, lat, lon;
    std::getline(ss, name, ',');
    std::getline(ss, lat, ',');
    std::getline(ss, lon, ',');
    for (const auto& t : truth["images"]) {
      if (t["name"] != name) continue;
      const Eigen::Vector3d a = enu.EnuFromWgs84(std::stod(lat), std::stod(lon), 0);
      const Eigen::Vector3d b = enu.EnuFromWgs84(t["lat"].get<double>(), t["lon"].get<double>(), 0);
      errors.push_back((a - b).head<2>().norm());
    }
  }
  std::sort(errors.begin(), errors.end());
  return errors;
}

Route RunRoute(const std::string& name, const std::string& cmd, const fs::path& ws,
               const Json& truth) {
  Route r;
  r.name = name;
  std::string log;
  const auto t0 = std::chrono::steady_clock::now();
  r.code = Run(cmd, &log);
  r.time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (r.code != 0) std::printf("%s: exit %d\n%s\n", name.c_str(), r.code, log.c_str());
  r.errors = CameraErrors(ws / "outputs" / "cameras.csv", truth);
  return r;
}

struct Agreement {
  double psnr_db = NAN, mean_abs = NAN, coverage = NAN;
};

// splats_geo.ply rendered north-up in the CRS (minus its offset) over the
// footprint of WS's ortho.tif, against ortho.tif's pixels (nearest).
Agreement SplatsGeoAgainstOrtho(const fs::path& splats_geo, const fs::path& ws) {
  Agreement a;
  const geoalign::GaussianSplats s = geoalign::ReadSplatsPly(splats_geo.string());
  const geoalign::GeorefResult g = geoalign::ReadGeorefJson((ws / "georef.json").string());
  const geoalign::NadirView nadir = geoalign::ReadNadirViewJson((ws / "nadir.json").string());
  const geoalign::GeoTransform gt = geoalign::OrthoGeoTransform(nadir, g);
  const cv::Mat ortho = cv::imread((ws / "nadir.png").string(), cv::IMREAD_UNCHANGED);
  if (ortho.empty() || ortho.channels() != 4) return a;
  // The ortho's corners in the CRS -> a north-up view at the ground GSD.
  Eigen::Vector2d lo(1e300, 1e300), hi(-1e300, -1e300);
  for (const auto& c : {Eigen::Vector2d(0, 0), Eigen::Vector2d(ortho.cols, 0),
                        Eigen::Vector2d(0, ortho.rows), Eigen::Vector2d(ortho.cols, ortho.rows)}) {
    const Eigen::Vector2d xy(gt[0] + c.x() * gt[1] + c.y() * gt[2],
                             gt[3] + c.x() * gt[4] + c.y() * gt[5]);
    lo = lo.cwiseMin(xy);
    hi = hi.cwiseMax(xy);
  }
  geoalign::NadirView v;
  v.gsd = g.ground_gsd_m;
  v.center = 0.5 * (lo + hi) - s.origin.head<2>();
  v.width = static_cast<int>(std::ceil((hi.x() - lo.x()) / v.gsd));
  v.height = static_cast<int>(std::ceil((hi.y() - lo.y()) / v.gsd));
  geoalign::GaussianSplats local = s;
  local.origin.setZero();
  geoalign::RgbaImageF img;
  geoalign::RenderSplats(local, v, geoalign::SplatRenderOptions(), &img);
  const geoalign::ImageU8 render = geoalign::ToRgbaU8(img);
  const double det = gt[1] * gt[5] - gt[2] * gt[4];
  double se = 0, ae = 0;
  size_t n = 0, inside = 0;
  for (int i = 0; i < v.height; ++i) {
    for (int j = 0; j < v.width; ++j) {
      const Eigen::Vector2d xy = v.ModelFromPixel({j, i}) + s.origin.head<2>();
      const double dx = xy.x() - gt[0], dy = xy.y() - gt[3];
      const double col = (gt[5] * dx - gt[2] * dy) / det, row = (-gt[4] * dx + gt[1] * dy) / det;
      const int c = static_cast<int>(std::floor(col)), r = static_cast<int>(std::floor(row));
      if (c < 0 || r < 0 || c >= ortho.cols || r >= ortho.rows) continue;
      const cv::Vec4b o = ortho.at<cv::Vec4b>(r, c);  // BGRA
      if (o[3] < 128) continue;
      ++inside;
      const uint8_t* p = &render.data[(static_cast<size_t>(i) * v.width + j) * 4];
      if (p[3] < 128) continue;
      for (int k = 0; k < 3; ++k) {
        const double d = static_cast<double>(p[k]) - o[2 - k];
        se += d * d;
        ae += std::abs(d);
      }
      n += 3;
    }
  }
  if (n == 0) return a;
  a.psnr_db = 10 * std::log10(255.0 * 255.0 / std::max(1e-9, se / static_cast<double>(n)));
  a.mean_abs = ae / static_cast<double>(n);
  a.coverage = inside ? static_cast<double>(n / 3) / static_cast<double>(inside) : NAN;
  return a;
}

}  // namespace

int main(int argc, char** argv) {
  fs::path out = fs::temp_directory_path() / "geoalign_bench_splats";
  std::string bin = GEOALIGN_BINARY, preset = "test";
  double spacing = 0.5;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string k = argv[i];
    if (k == "--out") out = argv[i + 1];
    if (k == "--geoalign") bin = argv[i + 1];
    if (k == "--preset") preset = argv[i + 1];
    if (k == "--spacing") spacing = std::stod(argv[i + 1]);
  }
  const fs::path survey = out / "survey";
  std::string log;
  if (!fs::exists(survey / "splats_world.ply")) {
    fs::remove_all(out);
    if (Run(bin + " synth --preset " + preset + " --splat-spacing " + std::to_string(spacing) +
                " --out " + Q(survey),
            &log) != 0) {
      std::printf("synth failed: %s\n", log.c_str());
      return 1;
    }
  }
  const Json truth = geoalign::ReadJsonFile(survey / "truth.json");
  const std::string sat = " --satellite " + Q(survey / "satellite.tif");
  const fs::path ws_ortho = out / "ws_ortho", ws_splats = out / "ws_splats";
  const Route ortho = RunRoute(
      "true ortho", bin + " run --images " + Q(survey / "images") + sat + " --out " + Q(ws_ortho),
      ws_ortho, truth);
  if (ortho.code != 0) return 1;
  // The same reconstruction for both routes.
  fs::remove_all(ws_splats);
  fs::create_directories(ws_splats);
  for (const char* f : {"model", "model_leveled", "level.json", "reconstruct.json", "manifest.json",
                        "colmap", "logs"}) {
    if (fs::exists(ws_ortho / f))
      fs::copy(ws_ortho / f, ws_splats / f, fs::copy_options::recursive);
  }
  double fit_rms = NAN;
  geoalign::ModelFromWorldOnCameras(survey / "truth.json", ws_splats, &fit_rms);
  const fs::path splats = out / "splats_model.ply";
  geoalign::PlaceSplatsInModel(survey / "splats_world.ply", survey / "truth.json", ws_splats,
                               splats);
  const Route route = RunRoute("splats",
                               bin + " run --images " + Q(survey / "images") + sat + " --out " +
                                   Q(ws_splats) + " --splats " + Q(splats),
                               ws_splats, truth);
  const geoalign::GaussianSplats placed = geoalign::ReadSplatsPly(splats.string());
  std::printf(
      "survey: preset %s, %zu photos, %zu splats at %.2f m (model fit on the cameras: "
      "%.2f m RMS)\n",
      preset.c_str(), truth["images"].size(), placed.size(), spacing, fit_rms);
  std::printf("%-11s %5s %9s %9s %9s %8s\n", "route", "photos", "median_m", "p90_m", "max_m",
              "time_s");
  for (const Route* r : {&ortho, &route}) {
    std::printf("%-11s %5zu %9.2f %9.2f %9.2f %8.1f\n", r->name.c_str(), r->errors.size(),
                r->Median(), r->P90(), r->errors.empty() ? NAN : r->errors.back(), r->time_s);
  }
  std::printf("splats / true ortho camera error (median): %.2f\n", route.Median() / ortho.Median());
  if (route.code != 0) return 1;
  const fs::path geo = ws_splats / "outputs" / "splats_geo.ply";
  for (const auto& [name, ws] : {std::pair<const char*, fs::path>{"splat route", ws_splats},
                                 {"true-ortho route", ws_ortho}}) {
    const Agreement a = SplatsGeoAgainstOrtho(geo, ws);
    std::printf(
        "splats_geo.ply rendered in EPSG CRS vs the %s's ortho.tif: PSNR %.1f dB, "
        "mean |diff| %.1f grey levels, %.0f%% of the ortho covered\n",
        name, a.psnr_db, a.mean_abs, 100 * a.coverage);
  }
  return 0;
}
