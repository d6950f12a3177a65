// Registration benchmark on the real rasters of ../shared/data (not a test).
//
// Genuine queries are cut from the rasters with a random rotation (0-360), a
// finer GSD than the satellite (0.25x-1x) and per tier an appearance change;
// cross-source tiers match one NAIP year (or its NIR band) against another,
// remap tones as another season, give the satellite 2-4x less detail, move
// shadows, or plant look-alike decoys; impostor tiers cut queries from places
// the raster does not contain. Success: the mapped query centre within 3
// satellite pixels, rotation within 2 degrees, scale within 3%.
// geoalign (no hints, and with the heading known) runs beside a plain OpenCV
// baseline (SIFT, ratio test, one RANSAC) on the same cases.
//
//   bench_register [--cases N] [--query-px P] [--seed S] [--tiers a,b,...]
//                  [--no-heading] [--no-baseline] [--timing N] [--threads T]
//                  [--no-dense-search] [--no-dense-refine] [--fields-dark F] [--verbose]
//                  [--dense-c2f 0|1] [--opencv-dft]
//                  [--no-nfa-gate]
//
// Impostor tiers (6 per seed x --cases): impostor-forest (Colorado forest
// outside the raster's half), impostor-fields (a far Turku tile),
// impostor-neighbour (the tiles next to Turku tile 00: the same site, no
// overlap), impostor-naip (another NAIP year's or NIR band's neighbouring
// fields: a cross-source look-alike), impostor-elsewhere (the Colorado raster
// outside the central crop searched), impostor-coarse (Turku tiles against
// tile 00 with 3x less detail). Impostor footprints are 0.25-1 (naip,
// elsewhere: 0.25-0.5) satellite px per query px.
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <memory>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <opencv2/calib3d.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "bench/bench_util.h"
#include "core/huge_pages.h"
#include "georef/raster.h"
#include "register/image_util.h"
#include "register/memory_raster.h"
#include "register/register.h"
#include "tests/moved_shadows.h"

using namespace geoalign;
using geoalign::bench::CpuSeconds;
using geoalign::bench::WallSeconds;
namespace fs = std::filesystem;

namespace {

std::string Uptime() {
  FILE* p = popen("uptime", "r");
  char buf[256] = {0};
  if (p) {
    if (!fgets(buf, sizeof buf, p)) buf[0] = 0;
    pclose(p);
  }
  std::string s(buf);
  if (!s.empty() && s.back() == '\n') s.pop_back();
  return s;
}

cv::Mat ReadWhole(const GeoRaster& r) {
  const RasterWindow w = r.Read(0, 0, r.Width(), r.Height(), r.Width(), r.Height());
  return MatFromImageU8(w.image);
}

// ---- appearance changes ----------------------------------------------------
void Photometric(cv::Mat* img, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(0, 1);
  std::vector<cv::Mat> ch;
  cv::split(*img, ch);
  for (auto& c : ch) c.convertTo(c, -1, 0.8 + 0.4 * u(rng), -20 + 40 * u(rng));
  cv::merge(ch, *img);
  const double gamma = 0.7 + 0.7 * u(rng);
  cv::Mat lut(1, 256, CV_8U);
  for (int i = 0; i < 256; ++i)
    lut.at<uint8_t>(i) = cv::saturate_cast<uint8_t>(255 * std::pow(i / 255.0, gamma));
  cv::LUT(*img, lut, *img);
  const double blur = 2.0 * u(rng);
  if (blur > 0.3) cv::GaussianBlur(*img, *img, cv::Size(0, 0), blur);
  cv::Mat noise(img->size(), CV_16SC3);
  // A generator of the case's own: OpenCV's per-thread one carries the state
  // the previous registration left, which would make a case depend on the
  // ones before it.
  cv::RNG noise_rng(rng());
  noise_rng.fill(noise, cv::RNG::NORMAL, 0, 8 * u(rng));
  cv::Mat i16;
  img->convertTo(i16, CV_16SC3);
  i16 += noise;
  i16.convertTo(*img, CV_8UC3);
  std::vector<uchar> jpg;
  cv::imencode(".jpg", *img, jpg, {cv::IMWRITE_JPEG_QUALITY, 30 + static_cast<int>(60 * u(rng))});
  *img = cv::imdecode(jpg, cv::IMREAD_COLOR);
}

// Blocks (blurred or filled) covering up to `max_fraction` of the image.
void Occlude(cv::Mat* img, double max_fraction, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(0, 1);
  const double target = max_fraction * u(rng) * img->total();
  double covered = 0;
  while (covered < target) {
    const int w = static_cast<int>(img->cols * (0.1 + 0.25 * u(rng)));
    const int h = static_cast<int>(img->rows * (0.1 + 0.25 * u(rng)));
    const cv::Rect r(static_cast<int>((img->cols - w) * u(rng)),
                     static_cast<int>((img->rows - h) * u(rng)), w, h);
    if (u(rng) < 0.5) {
      cv::GaussianBlur((*img)(r), (*img)(r), cv::Size(0, 0), 12);
    } else {
      (*img)(r).setTo(cv::Scalar(255 * u(rng), 255 * u(rng), 255 * u(rng)));
    }
    covered += w * h;
  }
}

void Seasonal(cv::Mat* img, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(0, 1);
  cv::Mat hsv;
  cv::cvtColor(*img, hsv, cv::COLOR_BGR2HSV);
  const int shift = static_cast<int>(8 + 14 * u(rng)) * (u(rng) < 0.5 ? -1 : 1);
  const double sat = 0.5 + 0.8 * u(rng);
  for (int y = 0; y < hsv.rows; ++y) {
    for (int x = 0; x < hsv.cols; ++x) {
      cv::Vec3b& p = hsv.at<cv::Vec3b>(y, x);
      int h = p[0];
      if (h > 25 && h < 95) h += shift;  // greens towards yellow/brown or blue
      p[0] = static_cast<uint8_t>((h + 180) % 180);
      p[1] = cv::saturate_cast<uint8_t>(p[1] * sat);
    }
  }
  cv::cvtColor(hsv, *img, cv::COLOR_HSV2BGR);
  // A tone curve (another sun height): contrast and gamma.
  const double gamma = 0.6 + 0.9 * u(rng), contrast = 0.7 + 0.6 * u(rng);
  cv::Mat lut(1, 256, CV_8U);
  for (int i = 0; i < 256; ++i) {
    const double v = 0.5 + contrast * (std::pow(i / 255.0, gamma) - 0.5);
    lut.at<uint8_t>(i) = cv::saturate_cast<uint8_t>(255 * v);
  }
  cv::LUT(*img, lut, *img);
}

// Shadows moved as by another sun: the dark areas lit, a shifted copy darkened.
// The shadows moved 1.2-3.2% of the width in a random direction.
void MoveShadows(cv::Mat* img, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(0, 1);
  const double ang = 2 * M_PI * u(rng), len = 0.012 * img->cols + 0.02 * img->cols * u(rng);
  testing::MoveShadows(img, Eigen::Vector2d(len * std::cos(ang), len * std::sin(ang)));
}

// ---- cases -------------------------------------------------------------------
struct Source {
  cv::Mat satellite;           // what is registered against
  cv::Mat query_source;        // what queries are cut from (same grid unless offset)
  Sim2 satellite_from_source;  // source pixel -> satellite pixel
  bool genuine = true;
  // Region of query_source the query centres are drawn from.
  cv::Rect centre_region;
};

struct Case {
  cv::Mat query, mask;
  cv::Mat satellite;  // per-case satellite when the tier changes it (else empty)
  Sim2 truth;         // satellite_from_query (genuine)
  bool genuine = true;
};

struct Outcome {
  bool accepted = false, success = false;
  double wall = 0, cpu = 0;
};

bool Judge(const Sim2& found, const Sim2& truth, int qw, int qh) {
  const Eigen::Vector2d c((qw - 1) / 2.0, (qh - 1) / 2.0);
  const double de = (found * c - truth * c).norm();
  const double dr = std::abs(std::remainder(DegFromRad(found.angle_rad - truth.angle_rad), 360.0));
  const double ds = std::abs(found.scale / truth.scale - 1.0);
  return de <= 3.0 && dr <= 2.0 && ds <= 0.03;
}

// Plain OpenCV baseline: SIFT, ratio test 0.75, one RANSAC; accepted with >= 10 inliers.
struct Baseline {
  cv::Ptr<cv::SIFT> sift = cv::SIFT::create();
  std::vector<cv::KeyPoint> sat_kp;
  cv::Mat sat_desc;
  cv::Ptr<cv::FlannBasedMatcher> matcher;
  void SetSatellite(const cv::Mat& sat) {
    cv::Mat g;
    cv::cvtColor(sat, g, cv::COLOR_BGR2GRAY);
    sat_kp.clear();
    sift->detectAndCompute(g, cv::noArray(), sat_kp, sat_desc);
    matcher = cv::makePtr<cv::FlannBasedMatcher>();
    matcher->add(std::vector<cv::Mat>{sat_desc});
    matcher->train();
  }
  bool Run(const cv::Mat& q, const cv::Mat& mask, Sim2* out) {
    cv::Mat g;
    cv::cvtColor(q, g, cv::COLOR_BGR2GRAY);
    std::vector<cv::KeyPoint> kp;
    cv::Mat desc;
    sift->detectAndCompute(g, mask, kp, desc);
    if (kp.size() < 3 || sat_kp.size() < 3) return false;
    std::vector<std::vector<cv::DMatch>> knn;
    matcher->knnMatch(desc, knn, 2);
    std::vector<cv::Point2f> a, b;
    for (const auto& m : knn) {
      if (m.size() == 2 && m[0].distance < 0.75f * m[1].distance) {
        a.push_back(kp[m[0].queryIdx].pt);
        b.push_back(sat_kp[m[0].trainIdx].pt);
      }
    }
    if (a.size() < 3) return false;
    cv::Mat inl;
    cv::theRNG().state = 1;  // reproducible, whatever ran before
    cv::Mat M = cv::estimateAffinePartial2D(a, b, inl, cv::RANSAC, 3.0);
    if (M.empty() || cv::countNonZero(inl) < 10) return false;
    const double s = std::hypot(M.at<double>(0, 0), M.at<double>(1, 0));
    *out = Sim2(s, std::atan2(M.at<double>(1, 0), M.at<double>(0, 0)),
                Eigen::Vector2d(M.at<double>(0, 2), M.at<double>(1, 2)));
    return true;
  }
};

struct TierStats {
  int genuine = 0, impostor = 0;
  int ok = 0, wrong = 0, rejected = 0;  // geoalign, no hints
  int ok_h = 0, wrong_h = 0;            // with heading
  int base_ok = 0, base_wrong = 0;
  int imp_acc = 0, imp_acc_h = 0, imp_acc_base = 0;
  int ok_nfa = 0, wrong_nfa = 0, imp_acc_nfa = 0;  // --compare-nfa: with the a-contrario gate
  std::vector<double> wall, cpu, wall_h, wall_base;
};

double Median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

struct Config {
  int cases = 8;
  int query_px = 512;
  uint64_t seed = 1;
  bool heading = true, baseline = true;
  int timing = 0;
  int threads = 0;
  bool verbose = false;
  bool dense_refine =
      true;  // --no-dense-refine: without the orientation-field polish of feature answers
  double fields_dark =
      -1;  // --fields-dark F: RegisterOptions::fields_dark_fraction (default: the tool's)
  bool dense_search = true;  // --no-dense-search: features only
  int dense_c2f = -1;        // --dense-c2f 0|1: dense.coarse_to_fine (default: the tool's)
  bool dense_fftw = true;    // --opencv-dft: dense.fftw off (OpenCV's dft)
  bool nfa_gate = true;      // --no-nfa-gate: the a-contrario gate off (the NFA still reported)
  // --compare-nfa: the gate off, and each case's verdict with it on derived
  // (registered again only where the gate could change the path taken).
  bool compare_nfa = false;
  std::vector<std::string> tiers;
};

Sim2 RandomTruth(std::mt19937_64& rng, const cv::Rect& centres, int q, double* rot_out) {
  std::uniform_real_distribution<double> u(0, 1);
  const double rot = 360 * u(rng);
  const double s = 0.25 + 0.75 * u(rng);  // satellite px per query px: finer query
  const Eigen::Vector2d c(centres.x + centres.width * u(rng), centres.y + centres.height * u(rng));
  Sim2 t(s, RadFromDeg(-rot), Eigen::Vector2d::Zero());
  t.translation = c - t * Eigen::Vector2d((q - 1) / 2.0, (q - 1) / 2.0);
  *rot_out = rot;
  return t;
}

struct NfaVerdict {
  bool accepted = false, success = false;
};

// The verdict of a case with the a-contrario gate on, from its registration
// `r` with the gate off: the same unless the gate refuses r's answer (its
// NFA over the threshold), which changes the path only for an answer of the
// features (accepted, or refused by the polish alone): those are registered
// again with the gate on. (A refusal by another test stays a refusal: the
// gate only adds a term; an accepted dense answer over the threshold is refused.)
NfaVerdict VerdictWithNfaGate(const RegistrationReport& r, const ImageU8& qi, const ImageU8& mi,
                              const RasterSource& raster, const RegisterOptions& options,
                              SatelliteIndex* index, const Case& c, int q) {
  auto judged = [&](const RegistrationReport& x) {
    return NfaVerdict{x.ok(), x.ok() && c.genuine && Judge(x.satellite_from_query, c.truth, q, q)};
  };
  const bool over = !(r.log10_nfa <= options.max_log10_nfa);
  const bool polish_refused =
      !r.ok() && r.method == "features" && r.confidence_terms.count("polish_agreement");
  if (!over || (!r.ok() && !polish_refused)) return judged(r);
  if (r.ok() && r.method == "dense") return NfaVerdict{};
  RegisterOptions gated = options;
  gated.nfa_gate = true;
  return judged(Register(qi, mi, raster, {}, gated, nullptr, index));
}

// A query of the impostor tiers impostor-neighbour, -naip, -elsewhere and
// -coarse (c->satellite set when the tier's satellite differs per case);
// false for another tier.
bool ImpostorCase(const std::string& tier, int q, const cv::Mat& col,
                  const std::vector<cv::Mat>& naip, const std::vector<cv::Mat>& naip_nir,
                  const std::vector<cv::Mat>& turku_near, const std::vector<cv::Mat>& turku_all,
                  std::mt19937_64& rng, Case* c, double* rot) {
  std::uniform_real_distribution<double> u(0, 1);
  // A random small footprint (0.25-0.5 satellite px per query px) whose centre
  // lies in `centres`: a footprint's half diagonal is at most 0.36 q x 0.5.
  auto small_truth = [&](const cv::Rect& centres) {
    Sim2 t = RandomTruth(rng, centres, q, rot);
    const double s = 0.25 + 0.25 * u(rng);
    const Eigen::Vector2d ctr = t * Eigen::Vector2d((q - 1) / 2.0, (q - 1) / 2.0);
    t.scale = s;
    t.translation = ctr - Sim2(s, t.angle_rad, Eigen::Vector2d::Zero()) *
                              Eigen::Vector2d((q - 1) / 2.0, (q - 1) / 2.0);
    return t;
  };
  const int reach = static_cast<int>(0.36 * q) + 4;  // half diagonal at scale 0.5, and a margin
  c->genuine = false;
  if (tier == "impostor-neighbour" || tier == "impostor-coarse") {
    // Another tile of the Turku site against tile 00 (the coarse tier's: 3x less detail).
    const auto& tiles = tier == "impostor-neighbour" ? turku_near : turku_all;
    const cv::Mat& src = tiles[static_cast<size_t>(u(rng) * tiles.size()) % tiles.size()];
    const int mg = static_cast<int>(0.5 * q) + 8;
    const Sim2 t = RandomTruth(rng, cv::Rect(mg, mg, src.cols - 2 * mg, src.rows - 2 * mg), q, rot);
    CutQuery(src, t, q, q, &c->query, &c->mask);
    if (u(rng) < 0.5) Seasonal(&c->query, rng);
    Photometric(&c->query, rng);
    return true;
  }
  if (tier == "impostor-naip") {
    // Year b's western half is searched; the query is year a's (or its NIR
    // band's) eastern fields, which the half does not contain.
    const int a = static_cast<int>(3 * u(rng)) % 3;
    const int b = (a + 1 + static_cast<int>(2 * u(rng)) % 2) % 3;
    const cv::Mat& src = u(rng) < 0.3 && !naip_nir[a].empty() ? naip_nir[a] : naip[a];
    const int half = naip[b].cols / 2;
    c->satellite = naip[b](cv::Rect(0, 0, half, naip[b].rows)).clone();
    const cv::Rect centres(half + reach, reach, src.cols - half - 2 * reach, src.rows - 2 * reach);
    CutQuery(src, small_truth(centres), q, q, &c->query, &c->mask);
    return true;
  }
  if (tier == "impostor-elsewhere") {
    // The Colorado raster outside the central 1536 x 1536 that is searched:
    // one of the four bands around it.
    const int side = static_cast<int>(4 * u(rng)) % 4;
    const int lo = reach, hi = std::max(lo + 1, 512 - reach), along = col.cols - 2 * reach;
    const cv::Rect band = side == 0   ? cv::Rect(lo, reach, hi - lo, along)
                          : side == 1 ? cv::Rect(2048 + reach, reach, hi - lo, along)
                          : side == 2 ? cv::Rect(reach, lo, along, hi - lo)
                                      : cv::Rect(reach, 2048 + reach, along, hi - lo);
    CutQuery(col, small_truth(band), q, q, &c->query, &c->mask);
    if (u(rng) < 0.5) Seasonal(&c->query, rng);
    Photometric(&c->query, rng);
    return true;
  }
  return false;
}

}  // namespace

int main(int argc, char** argv) {
  // As the geoalign program does (core/huge_pages.h), so the figures are its.
  geoalign::RestartWithMallocTunables(argv);
  Config cfg;
  std::string tiers_arg =
      "same-source,turku,naip-cross-year,naip-nir,seasonal,coarse-satellite,shadows,decoys,"
      "impostor-forest,impostor-fields,impostor-neighbour,impostor-naip,impostor-elsewhere,"
      "impostor-coarse";
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> std::string {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "error: %s needs a value\n", a.c_str());
        std::exit(2);
      }
      return argv[++i];
    };
    if (a == "--cases")
      cfg.cases = std::stoi(next());
    else if (a == "--query-px")
      cfg.query_px = std::stoi(next());
    else if (a == "--seed")
      cfg.seed = std::stoull(next());
    else if (a == "--tiers")
      tiers_arg = next();
    else if (a == "--no-heading")
      cfg.heading = false;
    else if (a == "--no-baseline")
      cfg.baseline = false;
    else if (a == "--timing")
      cfg.timing = std::stoi(next());
    else if (a == "--threads")
      cfg.threads = std::stoi(next());
    else if (a == "--verbose")
      cfg.verbose = true;
    else if (a == "--no-dense-refine")
      cfg.dense_refine = false;
    else if (a == "--fields-dark")
      cfg.fields_dark = std::stod(next());
    else if (a == "--no-dense-search")
      cfg.dense_search = false;
    else if (a == "--dense-c2f")
      cfg.dense_c2f = std::stoi(next());
    else if (a == "--opencv-dft")
      cfg.dense_fftw = false;
    else if (a == "--no-nfa-gate")
      cfg.nfa_gate = false;
    else if (a == "--compare-nfa")
      cfg.compare_nfa = true;
    else {
      std::fprintf(stderr, "error: unknown flag %s\n", a.c_str());
      return 2;
    }
  }
  std::stringstream ss(tiers_arg);
  for (std::string t; std::getline(ss, t, ',');)
    if (!t.empty()) cfg.tiers.push_back(t);
  const fs::path data = GEOALIGN_SHARED_DATA_DIR;
  const fs::path colorado = data / "sat_colorado_z18/colorado_z18.tif";
  if (!fs::exists(colorado)) {
    std::fprintf(stderr, "error: no shared data at %s\n", data.c_str());
    return 3;
  }
  std::printf("bench_register: %d cases per tier, query %d px, seed %llu\nuptime at start: %s\n",
              cfg.cases, cfg.query_px, static_cast<unsigned long long>(cfg.seed), Uptime().c_str());
  const auto col_r = GeoRaster::Open(colorado.string());
  const cv::Mat col = ReadWhole(*col_r);
  const auto tk0 = GeoRaster::Open((data / "sat_turku/sat_map_00.tif").string());
  const auto tk13 = GeoRaster::Open((data / "sat_turku/sat_map_13.tif").string());
  const cv::Mat turku0 = ReadWhole(*tk0), turku13 = ReadWhole(*tk13);
  // Tiles of the same Turku site (edge to edge with tile 00 or further; none overlaps it).
  std::vector<cv::Mat> turku_near, turku_all;
  for (const char* t : {"01", "02", "03", "06"})
    turku_near.push_back(ReadWhole(
        *GeoRaster::Open((data / "sat_turku" / ("sat_map_" + std::string(t) + ".tif")).string())));
  turku_all = turku_near;
  for (const char* t : {"04", "05", "08", "11", "12", "14"})
    turku_all.push_back(ReadWhole(
        *GeoRaster::Open((data / "sat_turku" / ("sat_map_" + std::string(t) + ".tif")).string())));
  cv::Mat turku0_coarse;
  {
    cv::Mat small;
    cv::resize(turku0, small, cv::Size(), 1.0 / 3, 1.0 / 3, cv::INTER_AREA);
    cv::resize(small, turku0_coarse, turku0.size(), 0, 0, cv::INTER_LINEAR);
  }
  const char* years[3] = {"naip_20090818.tif", "naip_20140720.tif", "naip_20200831.tif"};
  std::vector<std::unique_ptr<GeoRaster>> naip_r;
  std::vector<cv::Mat> naip, naip_nir;
  for (const char* y : years) {
    naip_r.push_back(GeoRaster::Open((data / "naip_minnesota" / y).string()));
    naip.push_back(ReadWhole(*naip_r.back()));
    cv::Mat all = cv::imread((data / "naip_minnesota" / y).string(), cv::IMREAD_UNCHANGED);
    cv::Mat nir;
    if (all.channels() == 4) {
      cv::extractChannel(all, nir, 3);
      cv::cvtColor(nir, nir, cv::COLOR_GRAY2BGR);
    }
    naip_nir.push_back(nir);
  }

  RegisterOptions options;
  options.num_threads = cfg.threads;
  options.features.num_threads = cfg.threads;
  options.dense_refine = cfg.dense_refine;
  if (cfg.fields_dark >= 0) options.fields_dark_fraction = cfg.fields_dark;
  options.dense_search = cfg.dense_search;
  if (cfg.dense_c2f >= 0) options.dense.coarse_to_fine = cfg.dense_c2f != 0;
  options.dense.fftw = cfg.dense_fftw;
  options.nfa_gate = cfg.nfa_gate && !cfg.compare_nfa;
  std::map<std::string, TierStats> stats;
  const int q = cfg.query_px;

  for (const std::string& tier : cfg.tiers) {
    std::mt19937_64 rng(cfg.seed * 1000003 + std::hash<std::string>()(tier));
    std::uniform_real_distribution<double> u(0, 1);
    TierStats& st = stats[tier];
    // Per-tier fixed satellite (cached index) unless a case brings its own.
    cv::Mat tier_sat;
    if (tier == "same-source" || tier == "seasonal" || tier == "shadows")
      tier_sat = col;
    else if (tier == "turku" || tier == "impostor-fields" || tier == "impostor-neighbour")
      tier_sat = turku0;
    else if (tier == "impostor-coarse")
      tier_sat = turku0_coarse;
    else if (tier == "impostor-elsewhere")
      tier_sat = col(cv::Rect(512, 512, 1536, 1536)).clone();
    else if (tier == "impostor-forest")
      tier_sat = col(cv::Rect(0, 0, 1280, 2560)).clone();
    std::unique_ptr<MemoryRaster> tier_raster;
    std::unique_ptr<SatelliteIndex> tier_index;
    Baseline base;
    if (!tier_sat.empty()) {
      tier_raster = std::make_unique<MemoryRaster>(tier_sat);
      tier_index = std::make_unique<SatelliteIndex>(*tier_raster, options);
      if (cfg.baseline) base.SetSatellite(tier_sat);
    }
    std::printf("\n== tier %s ==  (uptime: %s)\n", tier.c_str(), Uptime().c_str());
    std::fflush(stdout);
    for (int k = 0; k < cfg.cases; ++k) {
      Case c;
      double rot = 0;
      const int margin = static_cast<int>(0.5 * q * 1.0) + 8;
      auto region = [&](const cv::Mat& m) {
        const int mg = std::min(margin, std::min(m.cols, m.rows) / 2 - 20);
        return cv::Rect(mg, mg, m.cols - 2 * mg, m.rows - 2 * mg);
      };
      if (tier == "same-source" || tier == "seasonal" || tier == "shadows" || tier == "turku") {
        const cv::Mat& src = tier_sat;
        c.truth = RandomTruth(rng, region(src), q, &rot);
        CutQuery(src, c.truth, q, q, &c.query, &c.mask);
        if (tier == "seasonal") Seasonal(&c.query, rng);
        if (tier == "shadows") MoveShadows(&c.query, rng);
        Photometric(&c.query, rng);
        if (tier == "same-source" || tier == "turku") Occlude(&c.query, 0.4, rng);
      } else if (tier == "naip-cross-year" || tier == "naip-nir") {
        const int a = static_cast<int>(3 * u(rng)) % 3;
        const int b = (a + 1 + static_cast<int>(2 * u(rng)) % 2) % 3;
        const cv::Mat& src = tier == "naip-nir" && !naip_nir[a].empty() ? naip_nir[a] : naip[a];
        const Sim2 src_truth = RandomTruth(rng, region(src), q, &rot);
        CutQuery(src, src_truth, q, q, &c.query, &c.mask);
        // year a pixel -> year b pixel through the CRS.
        const Eigen::Vector2d o =
            naip_r[b]->PixelFromCrs(naip_r[a]->CrsFromPixel(Eigen::Vector2d(0, 0)));
        c.truth = Sim2(1.0, 0.0, o) * src_truth;
        c.satellite = naip[b];
      } else if (tier == "coarse-satellite" || tier == "decoys") {
        const cv::Mat src = col(cv::Rect(512, 512, 1536, 1536)).clone();
        c.truth = RandomTruth(rng, region(src), q, &rot);
        CutQuery(src, c.truth, q, q, &c.query, &c.mask);
        Photometric(&c.query, rng);
        cv::Mat sat = src.clone();
        if (tier == "coarse-satellite") {
          const double d = 2.0 + 2.0 * u(rng);
          cv::Mat small;
          cv::resize(sat, small, cv::Size(), 1.0 / d, 1.0 / d, cv::INTER_AREA);
          cv::resize(small, sat, sat.size(), 0, 0, cv::INTER_LINEAR);
        } else {
          // Copy about 45% of the true footprint to a far place, toned.
          const double fs = c.truth.scale * q;  // footprint side, satellite px
          const int side = static_cast<int>(fs * 0.67);
          const Eigen::Vector2d ctr = c.truth * Eigen::Vector2d((q - 1) / 2.0, (q - 1) / 2.0);
          const double half_side = side / 2;  // integer halving, as the cases were drawn
          cv::Rect from(static_cast<int>(ctr.x() - half_side),
                        static_cast<int>(ctr.y() - half_side), side, side);
          from &= cv::Rect(0, 0, sat.cols, sat.rows);
          for (int tries = 0; tries < 50; ++tries) {
            const cv::Point to(static_cast<int>((sat.cols - from.width) * u(rng)),
                               static_cast<int>((sat.rows - from.height) * u(rng)));
            const int half_w = from.width / 2,
                      half_h = from.height / 2;  // integer halving, as before
            if (std::hypot(to.x + half_w - ctr.x(), to.y + half_h - ctr.y()) < 1.2 * fs) continue;
            cv::Mat patch;
            src(from).convertTo(patch, -1, 0.92, 8);
            patch.copyTo(sat(cv::Rect(to, from.size())));
            break;
          }
        }
        c.satellite = sat;
      } else if (tier == "impostor-forest") {
        c.genuine = false;
        const Sim2 t = RandomTruth(
            rng, cv::Rect(1400 + margin / 2, margin, 2560 - 1400 - margin, 2560 - 2 * margin), q,
            &rot);
        CutQuery(col, t, q, q, &c.query, &c.mask);
        Photometric(&c.query, rng);
      } else if (tier == "impostor-fields") {
        c.genuine = false;
        const Sim2 t = RandomTruth(rng, region(turku13), q, &rot);
        CutQuery(turku13, t, q, q, &c.query, &c.mask);
        Photometric(&c.query, rng);
      } else if (!ImpostorCase(tier, q, col, naip, naip_nir, turku_near, turku_all, rng, &c,
                               &rot)) {
        std::fprintf(stderr, "error: unknown tier %s\n", tier.c_str());
        return 2;
      }
      // Registration.
      std::unique_ptr<MemoryRaster> case_raster;
      std::unique_ptr<SatelliteIndex> case_index;
      const RasterSource* raster = tier_raster.get();
      SatelliteIndex* index = tier_index.get();
      if (!c.satellite.empty()) {
        case_raster = std::make_unique<MemoryRaster>(c.satellite);
        case_index = std::make_unique<SatelliteIndex>(*case_raster, options);
        raster = case_raster.get();
        index = case_index.get();
        if (cfg.baseline) base.SetSatellite(c.satellite);
      }
      const ImageU8 qi = ImageU8FromMat(c.query), mi = ImageU8FromMat(c.mask);
      double w0 = WallSeconds(), c0 = CpuSeconds();
      const RegistrationReport r = Register(qi, mi, *raster, {}, options, nullptr, index);
      const double wall = WallSeconds() - w0, cpu = CpuSeconds() - c0;
      st.wall.push_back(wall);
      st.cpu.push_back(cpu);
      const bool succ = r.ok() && c.genuine && Judge(r.satellite_from_query, c.truth, q, q);
      const NfaVerdict nfa = cfg.compare_nfa
                                 ? VerdictWithNfaGate(r, qi, mi, *raster, options, index, c, q)
                                 : NfaVerdict{r.ok(), succ};
      RegistrationReport rh;
      if (cfg.heading) {
        RegistrationHints h;
        h.rotation_deg = WrapDegrees360(rot + (u(rng) - 0.5) * 10.0);  // known to +-5 degrees
        h.rotation_tolerance_deg = 10;
        w0 = WallSeconds();
        rh = Register(qi, mi, *raster, h, options, nullptr, index);
        st.wall_h.push_back(WallSeconds() - w0);
      }
      const bool succ_h =
          cfg.heading && rh.ok() && c.genuine && Judge(rh.satellite_from_query, c.truth, q, q);
      bool base_acc = false, base_succ = false;
      if (cfg.baseline) {
        Sim2 bm;
        w0 = WallSeconds();
        base_acc = base.Run(c.query, c.mask, &bm);
        st.wall_base.push_back(WallSeconds() - w0);
        base_succ = base_acc && c.genuine && Judge(bm, c.truth, q, q);
      }
      if (c.genuine) {
        ++st.genuine;
        st.ok += succ;
        st.wrong += r.ok() && !succ;
        st.rejected += !r.ok();
        st.ok_h += succ_h;
        st.wrong_h += cfg.heading && rh.ok() && !succ_h;
        st.base_ok += base_succ;
        st.base_wrong += base_acc && !base_succ;
        st.ok_nfa += nfa.success;
        st.wrong_nfa += nfa.accepted && !nfa.success;
      } else {
        ++st.impostor;
        st.imp_acc += r.ok();
        st.imp_acc_h += cfg.heading && rh.ok();
        st.imp_acc_base += base_acc;
        st.imp_acc_nfa += nfa.accepted;
      }
      std::printf(
          "  case %2d rot %6.1f scale %.3f: geoalign %-8s %s inl %4d conf %.2f nfa %6.1f (%s) "
          "agr %.3f  %5.1fs (cpu %5.1fs)%s%s\n",
          k, rot, c.truth.scale, r.status.c_str(),
          c.genuine ? (succ ? "right" : (r.ok() ? "WRONG" : "-")) : (r.ok() ? "ACCEPTED" : "-"),
          r.num_inliers, r.confidence, r.log10_nfa, r.method.c_str(), r.field_agreement, wall, cpu,
          cfg.heading ? (std::string(" | heading: ") + rh.status +
                         (c.genuine ? (succ_h ? " right" : (rh.ok() ? " WRONG" : "")) : ""))
                            .c_str()
                      : "",
          cfg.baseline
              ? (std::string(" | baseline: ") +
                 (base_acc ? (c.genuine ? (base_succ ? "right" : "WRONG") : "ACCEPTED") : "none"))
                    .c_str()
              : "");
      if (!r.ok() && !r.reason.empty()) std::printf("           reason: %s\n", r.reason.c_str());
      if (cfg.compare_nfa && nfa.accepted != r.ok())
        std::printf("           with the a-contrario gate: %s\n",
                    nfa.accepted ? (nfa.success ? "right" : "WRONG/ACCEPTED") : "rejected");
      if (cfg.verbose) {
        std::printf("           method: %s%s; timings", r.method.c_str(),
                    cfg.heading ? (" | heading: " + rh.method).c_str() : "");
        for (const auto& [k, v] : r.timings_s) std::printf(" %s=%.2f", k.c_str(), v);
        std::printf("\n");
      }
      if (cfg.verbose) {
        auto describe = [&](const char* what, const RegistrationReport& rr) {
          const Eigen::Vector2d qc((q - 1) / 2.0, (q - 1) / 2.0);
          const Eigen::Vector2d tc = c.truth * qc;
          std::printf("           %s: truth centre (%.1f %.1f) rot %.1f scale %.3f; terms", what,
                      tc.x(), tc.y(), WrapDegrees360(-DegFromRad(c.truth.angle_rad)),
                      c.truth.scale);
          for (const auto& [k, v] : rr.confidence_terms) std::printf(" %s=%.2f", k.c_str(), v);
          std::printf(" second %.2f", rr.second_best_ratio);
          if (rr.ok()) {
            const Sim2& fm = rr.satellite_from_query;
            std::printf(
                " | answer: centre off %.2f px, rotation off %.2f deg, scale off %.2f%%, dense "
                "%.3f, polished %d",
                (fm * qc - tc).norm(),
                std::abs(std::remainder(DegFromRad(fm.angle_rad - c.truth.angle_rad), 360.0)),
                100 * std::abs(fm.scale / c.truth.scale - 1), rr.dense_score,
                rr.dense_refined ? 1 : 0);
          }
          std::printf("\n");
          for (const RegistrationHypothesis& h : rr.hypotheses) {
            if (!h.verified) continue;
            const Eigen::Vector2d hc = h.satellite_from_query * qc;
            std::printf(
                "             %-12s s_hyp %.3f sector %5.1f: coarse %3d/%4d -> verified %3d dense "
                "%.3f sig %.1f  centre off %.1f px rot %.1f scale %.3f%s\n",
                h.stage.c_str(), h.scale_hypothesis, h.sector_deg, h.num_inliers, h.num_matches,
                h.verified_inliers, h.dense_score, h.significance, (hc - tc).norm(), h.rotation_deg,
                h.scale,
                c.genuine && Judge(h.satellite_from_query, c.truth, q, q) ? " (truth)" : "");
          }
        };
        describe("no hints", r);
        if (cfg.heading) describe("heading", rh);
      }
      std::fflush(stdout);
    }
    // One table per tier.
    std::printf("  %-18s | %5s | %-28s | %-18s | %-18s | %s\n", "tier", "n",
                "geoalign no hints ok/wrong/rej", "geoalign heading", "baseline ok/wrong",
                "median s (geoalign, heading, baseline)");
    if (st.genuine) {
      std::printf(
          "  %-18s | %5d | %6.2f  %4d %4d %4d        | %6.2f  wrong %3d   | %6.2f  wrong %3d   | "
          "%.1f %.1f %.1f (cpu %.1f)\n",
          tier.c_str(), st.genuine, st.ok / double(st.genuine), st.ok, st.wrong, st.rejected,
          st.ok_h / double(st.genuine), st.wrong_h, st.base_ok / double(st.genuine), st.base_wrong,
          Median(st.wall), Median(st.wall_h), Median(st.wall_base), Median(st.cpu));
    } else {
      std::printf(
          "  %-18s | %5d | impostors accepted %.2f      | %6.2f             | %6.2f             | "
          "%.1f %.1f %.1f (cpu %.1f)\n",
          tier.c_str(), st.impostor, st.imp_acc / double(st.impostor),
          st.imp_acc_h / double(st.impostor), st.imp_acc_base / double(st.impostor),
          Median(st.wall), Median(st.wall_h), Median(st.wall_base), Median(st.cpu));
    }
    if (cfg.compare_nfa) {
      std::printf(
          "  %-18s | with the a-contrario gate: right %d wrong %d, impostors accepted %d of %d\n",
          tier.c_str(), st.ok_nfa, st.wrong_nfa, st.imp_acc_nfa, st.impostor);
    }
    std::fflush(stdout);
  }

  // Summary.
  int g = 0, ok = 0, okh = 0, wr = 0, wrh = 0, bok = 0, bwr = 0, imp = 0, impa = 0, impah = 0,
      impab = 0;
  int hg = 0, hok = 0, hbok = 0;  // hard (cross-source) tiers
  int oknfa = 0, wrnfa = 0, impanfa = 0;
  std::vector<double> walls, cpus;
  for (const auto& [name, st] : stats) {
    oknfa += st.ok_nfa;
    wrnfa += st.wrong_nfa;
    impanfa += st.imp_acc_nfa;
    g += st.genuine;
    ok += st.ok;
    okh += st.ok_h;
    wr += st.wrong;
    wrh += st.wrong_h;
    bok += st.base_ok;
    bwr += st.base_wrong;
    imp += st.impostor;
    impa += st.imp_acc;
    impah += st.imp_acc_h;
    impab += st.imp_acc_base;
    if (name != "same-source" && name != "turku" && st.genuine) {
      hg += st.genuine;
      hok += st.ok;
      hbok += st.base_ok;
    }
    walls.insert(walls.end(), st.wall.begin(), st.wall.end());
    cpus.insert(cpus.end(), st.cpu.begin(), st.cpu.end());
  }
  std::printf(
      "\nSUMMARY genuine %d: geoalign %.3f (wrong %d) | heading %.3f (wrong %d) | baseline %.3f "
      "(wrong %d) ; "
      "hard tiers %d: geoalign %.3f baseline %.3f ; impostors %d accepted: geoalign %.3f heading "
      "%.3f baseline %.3f ; "
      "median %.1fs wall, %.1fs cpu per query (%d px) ; uptime %s\n",
      g, g ? ok / double(g) : 0, wr, g ? okh / double(g) : 0, wrh, g ? bok / double(g) : 0, bwr, hg,
      hg ? hok / double(hg) : 0, hg ? hbok / double(hg) : 0, imp, imp ? impa / double(imp) : 0,
      imp ? impah / double(imp) : 0, imp ? impab / double(imp) : 0, Median(walls), Median(cpus), q,
      Uptime().c_str());

  if (cfg.compare_nfa) {
    std::printf(
        "SUMMARY with the a-contrario gate (max_log10_nfa %.1f): genuine %d: geoalign %.3f (wrong "
        "%d) ; impostors %d accepted: %d (%.3f)\n",
        options.max_log10_nfa, g, g ? oknfa / double(g) : 0, wrnfa, imp, impanfa,
        imp ? impanfa / double(imp) : 0);
  }

  // Timing: a 1024 x 1024 query against the whole colorado raster, cold (no cache).
  if (cfg.timing > 0) {
    std::mt19937_64 rng(cfg.seed + 77);
    MemoryRaster raster(col);
    std::vector<double> w, c;
    int good = 0;
    for (int k = 0; k < cfg.timing; ++k) {
      double rot;
      cv::Rect reg(600, 600, 2560 - 1200, 2560 - 1200);
      const Sim2 t = RandomTruth(rng, reg, 1024, &rot);
      cv::Mat qq, mm;
      CutQuery(col, t, 1024, 1024, &qq, &mm);
      Photometric(&qq, rng);
      const double w0 = WallSeconds(), c0 = CpuSeconds();
      const RegistrationReport r =
          Register(ImageU8FromMat(qq), ImageU8FromMat(mm), raster, {}, options);
      w.push_back(WallSeconds() - w0);
      c.push_back(CpuSeconds() - c0);
      good += r.ok() && Judge(r.satellite_from_query, t, 1024, 1024);
      std::printf("  timing %d: %s (%s) %.1fs wall, %.1fs cpu;", k, r.status.c_str(),
                  r.method.c_str(), w.back(), c.back());
      for (const auto& [name, v] : r.timings_s) std::printf(" %s=%.2f", name.c_str(), v);
      std::printf("\n");
      if (cfg.verbose) {
        for (const RegistrationHypothesis& h : r.hypotheses) {
          if (h.verified)
            std::printf("      verified %s coarse %d -> %d dense %.2f\n", h.stage.c_str(),
                        h.num_inliers, h.verified_inliers, h.dense_score);
        }
      }
    }
    std::printf(
        "TIMING 1024x1024 vs colorado 2560x2560, cold: median %.2fs wall, %.2fs cpu (cpu/2 = "
        "%.2fs), %d/%d right; uptime %s\n",
        Median(w), Median(c), Median(c) / 2, good, cfg.timing, Uptime().c_str());
  }
  return 0;
}
