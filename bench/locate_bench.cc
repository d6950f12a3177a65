// Localisation benchmark (not a test): `geoalign locate`'s library on a
// generated survey with known truth (synth/, the `test` preset's world and
// camera, more photos, GPS noise of a chosen sigma), in two tiers:
//   gps     each photo's own EXIF GPS as its prior (GNSS correction): the
//           fixes' error against truth beside the GNSS error alone;
//   denied  no GPS: an area prior (300 m) for the first photo, then the
//           sequence (the previous fix, the window growing with time).
// Per tier: share localised, median / p90 horizontal error of the fixes,
// wrong fixes (ok but more than 10 m off), median sigma_m and the share of
// fixes within 2 sigma_m of the truth (the error bars' calibration), time
// per photo.
//
//   bench_locate [--images N] [--gps-noise-m S] [--gps-radius-m R] [--seed S]
//                [--tiers gps,denied] [--survey DIR (reuse)] [--out DIR] [--threads T]
//                [--resection] [--xmp none|dji]
// A bad-GNSS tier: --gps-noise-m 25 --gps-radius-m 90 (the window about 3
// sigma of the noise); an attitude tier: --xmp dji (gimbal angles and
// RelativeAltitude in the photos, with their noise and bias).
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include "core/json_io.h"
#include "georef/dem.h"
#include "georef/geodesy.h"
#include "georef/raster.h"
#include "locate/locate.h"
#include "synth/survey.h"

using namespace geoalign;
namespace fs = std::filesystem;

namespace {

struct BenchArgs {
  int images = 30;
  double gps_noise_m = 4.0;
  double gps_radius_m = 30.0;
  uint64_t seed = 11;
  std::string tiers = "gps,denied";
  std::string survey;
  std::string out = "/tmp/bench_locate";
  int threads = 0;
  bool resection = false;
  std::string xmp = "none";  // synth --xmp: "dji" writes gimbal attitude and RelativeAltitude
};

double CpuSeconds() {
  timespec ts;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

BenchArgs ParseArgs(int argc, char** argv) {
  BenchArgs a;
  for (int i = 1; i < argc; i += 2) {
    const std::string k = argv[i];
    if (k == "--resection") {
      a.resection = true;
      --i;
      continue;
    }
    const std::string v = i + 1 < argc ? argv[i + 1] : "";
    if (k == "--images")
      a.images = std::atoi(v.c_str());
    else if (k == "--gps-noise-m")
      a.gps_noise_m = std::atof(v.c_str());
    else if (k == "--gps-radius-m")
      a.gps_radius_m = std::atof(v.c_str());
    else if (k == "--seed")
      a.seed = std::strtoull(v.c_str(), nullptr, 10);
    else if (k == "--tiers")
      a.tiers = v;
    else if (k == "--survey")
      a.survey = v;
    else if (k == "--out")
      a.out = v;
    else if (k == "--xmp")
      a.xmp = v;
    else if (k == "--threads")
      a.threads = std::atoi(v.c_str());
    else {
      std::fprintf(stderr, "bench_locate: unknown option %s\n", k.c_str());
      std::exit(2);
    }
  }
  return a;
}

fs::path MakeSurvey(const BenchArgs& a) {
  if (!a.survey.empty()) return a.survey;
  SynthSurveyOptions o;
  ApplySynthOptionsJson(ReadJsonFile(FindSynthPreset("test")), &o);
  o.out_dir = (fs::path(a.out) / "survey").string();
  o.seed = a.seed;
  o.flight.num_images = a.images;
  o.gps_noise_m = a.gps_noise_m;
  o.xmp = a.xmp;
  o.num_threads = a.threads;
  const auto t0 = std::chrono::steady_clock::now();
  GenerateSynthSurvey(o);
  std::printf("survey: %d photos, GPS noise %.1f m per axis, XMP %s, made in %.1f s: %s\n",
              a.images, a.gps_noise_m, a.xmp.c_str(),
              std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(),
              o.out_dir.c_str());
  return o.out_dir;
}

double Percentile(std::vector<double> v, double q) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<size_t>(q * (v.size() - 1) + 0.5))];
}

double HorizontalM(double lat0, double lon0, double lat, double lon) {
  const LocalEnu enu(lat0, lon0, 0.0);
  return enu.EnuFromWgs84(lat, lon, 0.0).head<2>().norm();
}

const Json& TruthOf(const Json& truth, const std::string& name) {
  for (const Json& t : truth["images"])
    if (t["name"] == name) return t;
  std::fprintf(stderr, "bench_locate: no truth for %s\n", name.c_str());
  std::exit(1);
}

void RunTier(const std::string& tier, const fs::path& survey, const Json& truth,
             const BenchArgs& a) {
  LocateOptions options;
  options.gps_radius_m = a.gps_radius_m;
  options.resection = a.resection;
  options.registration.num_threads = a.threads;
  options.registration.features.num_threads = a.threads;
  if (tier == "denied") {
    options.use_gps_prior = false;
    options.prior_lat = truth["origin"]["lat"].get<double>();
    options.prior_lon = truth["origin"]["lon"].get<double>();
    options.prior_radius_m = 300;
  }
  const auto satellite = GeoRaster::Open((survey / "satellite.tif").string());
  const auto dem = DemRaster::Open((survey / "dem.tif").string(), DemOptions{"ellipsoid"});
  const auto t0 = std::chrono::steady_clock::now();
  const double cpu0 = CpuSeconds();
  const LocateReport report =
      LocatePhotos(ListPhotos(survey / "images"), *satellite, dem.get(), options);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const double cpu = CpuSeconds() - cpu0;
  std::vector<double> errors, gnss, sigmas;
  int wrong = 0, within_2_sigma = 0;
  for (const LocatedPhoto& p : report.photos) {
    const Json& t = TruthOf(truth, p.name);
    const double lat = t["lat"].get<double>(), lon = t["lon"].get<double>();
    if (t["exif_gps"].is_object())
      gnss.push_back(HorizontalM(lat, lon, t["exif_gps"]["lat"].get<double>(),
                                 t["exif_gps"]["lon"].get<double>()));
    if (!p.ok()) continue;
    const double e = HorizontalM(lat, lon, p.lat, p.lon);
    errors.push_back(e);
    sigmas.push_back(p.sigma_m);
    wrong += e > 10.0;
    within_2_sigma += e <= 2.0 * p.sigma_m;
  }
  const size_t n = report.photos.size();
  std::printf(
      "%-7s localised %3d/%zu (%5.1f%%)  error median %5.2f m  p90 %5.2f m  wrong(>10 m) %d  "
      "sigma median %4.2f m  within 2 sigma %5.1f%%  %.2f s/photo (cpu %.2f s)",
      tier.c_str(), report.num_ok, n, 100.0 * report.num_ok / n, Percentile(errors, 0.5),
      Percentile(errors, 0.9), wrong, Percentile(sigmas, 0.5),
      errors.empty() ? 0.0 : 100.0 * within_2_sigma / static_cast<double>(errors.size()), wall / n,
      cpu / n);
  if (tier == "gps" && !gnss.empty())
    std::printf("  | GNSS alone: median %5.2f m  p90 %5.2f m", Percentile(gnss, 0.5),
                Percentile(gnss, 0.9));
  std::printf("\n");
}

}  // namespace

int main(int argc, char** argv) {
  if (argc > 1 && (!std::strcmp(argv[1], "--help") || !std::strcmp(argv[1], "-h"))) {
    std::printf(
        "bench_locate [--images N=30] [--gps-noise-m S=4] [--gps-radius-m R=30] [--seed S=11]\n"
        "             [--tiers gps,denied] [--survey DIR] [--out DIR=/tmp/bench_locate] "
        "[--threads T] [--resection] [--xmp none|dji]\n");
    return 0;
  }
  const BenchArgs a = ParseArgs(argc, argv);
  try {
    const fs::path survey = MakeSurvey(a);
    const Json truth = ReadJsonFile(survey / "truth.json");
    std::string tiers = a.tiers + ",";
    for (size_t p = 0; (p = tiers.find(',')) != std::string::npos; tiers.erase(0, p + 1)) {
      const std::string tier = tiers.substr(0, p);
      if (tier == "gps" || tier == "denied")
        RunTier(tier, survey, truth, a);
      else if (!tier.empty())
        std::fprintf(stderr, "bench_locate: unknown tier %s\n", tier.c_str());
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
  return 0;
}
