// The dense stage's FFT search on the NAIP rasters of ../shared/data (not a test).
//
// 1. One template correlation (FieldCorrelator::Correlate) at the sizes of the
//    NAIP search (the 2020 raster at level 1, a template disc of 64 level px
//    radius), against the complex route it replaced (the field as one complex
//    image: a complex DFT of the whole padded template and a complex inverse),
//    CPU seconds per call, one thread; and by FFTW3 (measured and estimated
//    plans) against OpenCV's dft, alternately, the score maps compared.
// 2. DenseSearch of NAIP 2014 queries against the 2020 raster over the whole
//    rotation sweep and the scales the registration searches, exhaustive (by
//    each FFT route) and coarse to fine (as by default, with small footprints
//    searched exhaustively, and over every scale): CPU and wall seconds, the hypotheses correlated,
//    and where the first candidate near the truth ranks (the refinement starts from the candidates;
//    near: centre within 3 level px x 4, rotation within one step, scale within one step).
//
//   bench_dense [--cases N] [--seed S] [--query-px P] [--calls C] [--threads T]
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "bench/bench_util.h"
#include "register/dense_search.h"
#include "register/gate.h"
#include "register/image_util.h"
#include "register/memory_raster.h"
#include "register/orientation_field.h"
#include "register/register.h"
#include "tests/register/known_truth.h"

using namespace geoalign;
using geoalign::bench::CpuSeconds;
using geoalign::bench::WallSeconds;
namespace fs = std::filesystem;

namespace {

// The complex route: Re(IDFT(R conj(T))) with both fields as complex images.
cv::Mat ComplexCorrelation(const cv::Mat& ref_spectrum, cv::Size dft_size, const cv::Mat& templ) {
  cv::Mat tp = cv::Mat::zeros(dft_size, CV_32FC2);
  templ.copyTo(tp(cv::Rect(0, 0, templ.cols, templ.rows)));
  cv::Mat ts, prod, corr;
  cv::dft(tp, ts, cv::DFT_COMPLEX_OUTPUT);
  cv::mulSpectrums(ref_spectrum, ts, prod, 0, true);
  cv::idft(prod, corr, cv::DFT_SCALE);
  return corr;
}

// The real route's DFTs alone: each channel's CCS spectrum (over the
// template's rows when `nonzero_rows`), two products, one real inverse.
cv::Mat RealCorrelation(const cv::Mat& ref_c, const cv::Mat& ref_s, cv::Size dft_size,
                        const cv::Mat& templ, bool nonzero_rows) {
  std::vector<cv::Mat> p;
  cv::split(templ, p);
  cv::Mat prod, prod_s, corr;
  cv::Mat spectra[2];
  for (int i = 0; i < 2; ++i) {
    cv::Mat padded = cv::Mat::zeros(dft_size, CV_32F);
    p[i].copyTo(padded(cv::Rect(0, 0, templ.cols, templ.rows)));
    cv::dft(padded, spectra[i], 0, nonzero_rows ? templ.rows : 0);
  }
  cv::mulSpectrums(ref_c, spectra[0], prod, 0, true);
  cv::mulSpectrums(ref_s, spectra[1], prod_s, 0, true);
  prod += prod_s;
  cv::idft(prod, corr, cv::DFT_SCALE | cv::DFT_REAL_OUTPUT);
  return corr;
}

void BenchCorrelation(const cv::Mat& sat_grey, int calls) {
  cv::Mat level;
  cv::resize(sat_grey, level, cv::Size(sat_grey.cols / 2, sat_grey.rows / 2), 0, 0, cv::INTER_AREA);
  const cv::Mat ref = ComputeOrientationField(level, cv::Mat(), 1.0, 1.5);
  const int max_template = 2 * 64 + 8, radius = 64, side = 2 * (radius + 1) + 1;
  const cv::Point centre(level.cols / 2, level.rows / 2);
  cv::Mat disc = cv::Mat::zeros(side, side, CV_8U);
  cv::circle(disc, cv::Point(side / 2, side / 2), radius, cv::Scalar(255), cv::FILLED);
  const cv::Mat patch = level(cv::Rect(centre.x - side / 2, centre.y - side / 2, side, side));
  const cv::Mat templ = ComputeOrientationField(patch, disc, 1.0, 1.5);
  double t_plan = CpuSeconds();
  const FieldCorrelator corr(ref, cv::Size(max_template, max_template), FftRoute::kOpenCv);
  const double plan_cv = CpuSeconds() - t_plan;
  t_plan = CpuSeconds();
  const FieldCorrelator fftw_measure(ref, cv::Size(max_template, max_template),
                                     FftRoute::kFftwMeasure);
  fftw_measure.Correlate(templ, cv::Point2d(side / 2, side / 2), radius);  // the rows' plan
  const double plan_measure = CpuSeconds() - t_plan;
  t_plan = CpuSeconds();
  const FieldCorrelator fftw_estimate(ref, cv::Size(max_template, max_template),
                                      FftRoute::kFftwEstimate);
  fftw_estimate.Correlate(templ, cv::Point2d(side / 2, side / 2), radius);
  const double plan_estimate = CpuSeconds() - t_plan;
  const cv::Size dft_size(cv::getOptimalDFTSize(ref.cols + max_template),
                          cv::getOptimalDFTSize(ref.rows + max_template));
  cv::Mat padded = cv::Mat::zeros(dft_size, CV_32FC2), ref_spectrum;
  ref.copyTo(padded(cv::Rect(0, 0, ref.cols, ref.rows)));
  cv::dft(padded, ref_spectrum, cv::DFT_COMPLEX_OUTPUT);
  // Warm-up (the energy map, the DFTs' buffers, the allocator's arenas): the
  // first loop timed would otherwise pay for them.
  cv::Mat c;
  for (int k = 0; k < calls; ++k) {
    corr.Correlate(templ, cv::Point2d(side / 2, side / 2), radius);
    c = ComplexCorrelation(ref_spectrum, dft_size, templ);
  }
  double t0 = CpuSeconds();
  cv::Mat score;
  for (int k = 0; k < calls; ++k)
    score = corr.Correlate(templ, cv::Point2d(side / 2, side / 2), radius);
  const double real_route = (CpuSeconds() - t0) / calls;
  t0 = CpuSeconds();
  for (int k = 0; k < calls; ++k) c = ComplexCorrelation(ref_spectrum, dft_size, templ);
  const double complex_route = (CpuSeconds() - t0) / calls;
  std::vector<cv::Mat> rp;
  cv::split(ref, rp);
  cv::Mat ref_c, ref_s;
  for (int i = 0; i < 2; ++i) {
    cv::Mat pad = cv::Mat::zeros(dft_size, CV_32F);
    rp[i].copyTo(pad(cv::Rect(0, 0, ref.cols, ref.rows)));
    cv::dft(pad, i == 0 ? ref_c : ref_s);
  }
  double real_dft[2];
  for (int nz = 0; nz < 2; ++nz) {
    t0 = CpuSeconds();
    for (int k = 0; k < calls; ++k) c = RealCorrelation(ref_c, ref_s, dft_size, templ, nz == 1);
    real_dft[nz] = (CpuSeconds() - t0) / calls;
  }
  t0 = CpuSeconds();
  for (int k = 0; k < calls; ++k)
    score = corr.Correlate(templ, cv::Point2d(side / 2, side / 2), radius);
  const double real_again = (CpuSeconds() - t0) / calls;
  std::printf(
      "real route DFTs only: %.2f ms/call, with nonzeroRows %.2f ms/call; Correlate timed again "
      "after them: %.2f ms/call\n",
      1e3 * real_dft[0], 1e3 * real_dft[1], 1e3 * real_again);
  // FFTW3, alternately with OpenCV's route (rounds of `calls`), score maps compared.
  double t_cv = 0, t_measure = 0, t_estimate = 0;
  cv::Mat s_cv, s_measure, s_estimate;
  for (int round = 0; round < 3; ++round) {
    t0 = CpuSeconds();
    for (int k = 0; k < calls; ++k)
      s_cv = corr.Correlate(templ, cv::Point2d(side / 2, side / 2), radius);
    t_cv += CpuSeconds() - t0;
    t0 = CpuSeconds();
    for (int k = 0; k < calls; ++k)
      s_measure = fftw_measure.Correlate(templ, cv::Point2d(side / 2, side / 2), radius);
    t_measure += CpuSeconds() - t0;
    t0 = CpuSeconds();
    for (int k = 0; k < calls; ++k)
      s_estimate = fftw_estimate.Correlate(templ, cv::Point2d(side / 2, side / 2), radius);
    t_estimate += CpuSeconds() - t0;
  }
  double diff_m = 0, diff_e = 0;
  cv::minMaxLoc(cv::abs(s_measure - s_cv), nullptr, &diff_m);
  cv::minMaxLoc(cv::abs(s_estimate - s_cv), nullptr, &diff_e);
  std::printf(
      "Correlate, 3 x %d calls alternately: OpenCV dft %.2f ms/call, FFTW measured plans %.2f "
      "ms/call (%.2fx), FFTW estimated plans %.2f ms/call (%.2fx); set-up (spectra + plans, CPU "
      "s): OpenCV %.3f, FFTW_MEASURE %.3f, FFTW_ESTIMATE %.3f; max |score difference| from "
      "OpenCV's: %.2g / %.2g\n",
      calls, 1e3 * t_cv / (3 * calls), 1e3 * t_measure / (3 * calls), t_cv / t_measure,
      1e3 * t_estimate / (3 * calls), t_cv / t_estimate, plan_cv, plan_measure, plan_estimate,
      diff_m, diff_e);
  // Both routes agree: the complex route's real part at the peak placement.
  cv::Point peak;
  cv::minMaxLoc(score, nullptr, nullptr, nullptr, &peak);
  std::printf(
      "correlation: reference %dx%d, DFT %dx%d, template %dx%d: real CCS route %.2f ms/call "
      "(score map included), complex route %.2f ms/call (DFTs only): %.2fx; peak at (%d %d), "
      "true (%d %d)\n",
      ref.cols, ref.rows, dft_size.width, dft_size.height, side, side, 1e3 * real_route,
      1e3 * complex_route, complex_route / real_route, peak.x, peak.y, centre.x, centre.y);
}

struct SearchRun {
  double cpu = 0, wall = 0;
  std::vector<DenseCandidate> found;
};

SearchRun RunSearch(const cv::Mat& query, const cv::Mat& mask, const RasterSource& sat,
                    const std::vector<double>& scales, const std::vector<double>& rotations,
                    bool coarse_to_fine, bool fftw, double coarse_min_footprint = -1) {
  DenseSearchOptions o;
  o.coarse_to_fine = coarse_to_fine;
  o.fftw = fftw;
  if (coarse_min_footprint >= 0) o.coarse_min_footprint = coarse_min_footprint;
  DenseLevelCache cache(sat);  // fresh: the fields' cost is in both
  SearchRun r;
  const double c0 = CpuSeconds(), w0 = WallSeconds();
  r.found = DenseSearch(query, mask, sat, cv::Rect(), scales, rotations, o, &cache);
  r.cpu = CpuSeconds() - c0;
  r.wall = WallSeconds() - w0;
  return r;
}

int RankNearTruth(const std::vector<DenseCandidate>& found, const Sim2& truth, int q,
                  double step_factor = 1.0) {
  const DenseSearchOptions o;
  const Eigen::Vector2d qc((q - 1) / 2.0, (q - 1) / 2.0);
  for (size_t i = 0; i < found.size(); ++i) {
    const DenseCandidate& c = found[i];
    const double dr =
        std::abs(WrapDegrees180(DegFromRad(c.satellite_from_query.angle_rad - truth.angle_rad)));
    const double ds = std::abs(std::log(c.scale / truth.scale));
    if ((c.satellite_from_query * qc - truth * qc).norm() <= 12.0 * (1 << c.level) &&
        dr <= step_factor * o.rotation_step_deg && ds <= step_factor * std::log(o.scale_step))
      return static_cast<int>(i);
  }
  return -1;
}

}  // namespace

int main(int argc, char** argv) {
  int cases = 4, q = 512, calls = 40, threads = 1;
  double coarse_div = 2;
  int coarse_grid = 2;  // --coarse-grid: its hypotheses every this many of the grid's  //
                        // --coarse-div: the diagnostic coarse pass's resolution divisor
  uint64_t seed = 1;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string a = argv[i], v = argv[i + 1];
    if (a == "--cases") {
      cases = std::stoi(v);
    } else if (a == "--seed") {
      seed = std::stoull(v);
    } else if (a == "--query-px") {
      q = std::stoi(v);
    } else if (a == "--calls") {
      calls = std::stoi(v);
    } else if (a == "--coarse-div") {
      coarse_div = std::stod(v);
    } else if (a == "--coarse-grid") {
      coarse_grid = std::stoi(v);
    } else if (a == "--threads") {
      threads = std::stoi(v);
    } else {
      std::fprintf(stderr, "error: unknown flag %s\n", a.c_str());
      return 2;
    }
  }
  const fs::path dir = fs::path(GEOALIGN_SHARED_DATA_DIR) / "naip_minnesota";
  const cv::Mat y2014 = cv::imread((dir / "naip_20140720.tif").string(), cv::IMREAD_COLOR);
  const cv::Mat y2020 = cv::imread((dir / "naip_20200831.tif").string(), cv::IMREAD_COLOR);
  if (y2014.empty() || y2020.empty()) {
    std::fprintf(stderr, "error: no NAIP rasters in %s\n", dir.string().c_str());
    return 3;
  }
  cv::setNumThreads(1);
  if (calls > 0) BenchCorrelation(GreyOf(y2020), calls);
  cv::setNumThreads(threads);  // 1 (default): CPU times of one thread
  const MemoryRaster sat(y2020);
  // The scales and rotations the registration searches without hints
  // (register/dense_stage.cc): the footprint at most 1.5 x the raster.
  const RegisterOptions ro;
  std::vector<double> scales, rotations;
  for (double v = SearchMinScale(ro, q); v <= ro.max_scale * 1.0001; v *= ro.dense.scale_step)
    if (v * q <= ro.max_footprint_over_raster * std::max(y2020.cols, y2020.rows))
      scales.push_back(v);
  for (double d = 0; d < 360 - 1e-9; d += ro.dense.rotation_step_deg) rotations.push_back(d);
  std::printf("search: %zu scales x %zu rotations, query %d px, threads %d\n", scales.size(),
              rotations.size(), q, cv::getNumThreads());
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  double cpu_e = 0, cpu_c = 0, cpu_cv = 0, cpu_a = 0;
  for (int k = 0; k < cases; ++k) {
    const double rot = 360 * u(rng), s = 0.25 + 0.75 * u(rng);
    const int margin = static_cast<int>(0.5 * q) + 8;
    const Eigen::Vector2d centre(margin + (y2014.cols - 2 * margin) * u(rng),
                                 margin + (y2014.rows - 2 * margin) * u(rng));
    // 2014 and 2020 share the 5 m grid's origin to within a pixel (gdalinfo);
    // the truth is judged to a level pixel here.
    const Sim2 truth = Truth(s, rot, centre, q, q);
    cv::Mat img, mask;
    CutQuery(y2014, truth, q, q, &img, &mask);
    const cv::Mat grey = GreyOf(img);
    // Exhaustive by each FFT route (the same answers expected), then coarse to
    // fine by the default route.
    const SearchRun ecv = RunSearch(grey, mask, sat, scales, rotations, false, false);
    const SearchRun e = RunSearch(grey, mask, sat, scales, rotations, false, true);
    const SearchRun c = RunSearch(grey, mask, sat, scales, rotations, true, true);
    // Coarse to fine over every scale (as before dense.coarse_min_footprint).
    const SearchRun a = RunSearch(grey, mask, sat, scales, rotations, true, true, 0);
    cpu_a += a.cpu;
    std::printf(
        "  case %d: coarse to fine over every scale: %.2f s CPU (%.2f s wall), truth at rank %d "
        "of %zu\n",
        k, a.cpu, a.wall, RankNearTruth(a.found, truth, q), a.found.size());
    cpu_cv += ecv.cpu;
    const bool same_routes = !e.found.empty() && !ecv.found.empty() &&
                             e.found.size() == ecv.found.size() &&
                             MaxCornerError(e.found[0].satellite_from_query,
                                            ecv.found[0].satellite_from_query, q, q) < 1e-6;
    std::printf(
        "  case %d: exhaustive, OpenCV dft %.2f s CPU (%.2f s wall), FFTW %.2f s CPU (%.2f s "
        "wall): %.2fx; the same top candidate and count: %s (scores %.5f / %.5f)\n",
        k, ecv.cpu, ecv.wall, e.cpu, e.wall, ecv.cpu / e.cpu, same_routes ? "yes" : "no",
        ecv.found.empty() ? 0.0 : ecv.found[0].score, e.found.empty() ? 0.0 : e.found[0].score);
    // The coarse pass alone (as DenseSearch runs it), all its distinct poses
    // ranked: where the truth ranks among them.
    int coarse_rank = -1;
    {
      DenseSearchOptions co;
      co.coarse_to_fine = false;
      co.template_px /= coarse_div;
      co.max_megapixels /= coarse_div * coarse_div;
      co.rotation_step_deg *= coarse_grid;
      co.scale_step = std::pow(co.scale_step, coarse_grid);
      co.candidates = 1000;
      std::vector<double> cs, cr;
      for (size_t i = 0; i < scales.size(); i += coarse_grid) cs.push_back(scales[i]);
      for (size_t i = 0; i < rotations.size(); i += coarse_grid) cr.push_back(rotations[i]);
      DenseLevelCache cache(sat);
      coarse_rank = RankNearTruth(DenseSearch(grey, mask, sat, cv::Rect(), cs, cr, co, &cache),
                                  truth, q, coarse_grid);
    }
    std::printf("  case %d: the truth ranks %d among the coarse pass's distinct poses\n", k,
                coarse_rank);
    cpu_e += e.cpu;
    cpu_c += c.cpu;
    const bool same_top = !e.found.empty() && !c.found.empty() &&
                          MaxCornerError(e.found[0].satellite_from_query,
                                         c.found[0].satellite_from_query, q, q) < 1e-6;
    std::printf(
        "  case %d rot %6.1f scale %.3f: exhaustive %.2f s CPU (%.2f s wall), truth at rank %d of "
        "%zu | coarse to fine %.2f s CPU (%.2f s wall), truth at rank %d of %zu | same top "
        "candidate: %s\n",
        k, rot, s, e.cpu, e.wall, RankNearTruth(e.found, truth, q), e.found.size(), c.cpu, c.wall,
        RankNearTruth(c.found, truth, q), c.found.size(), same_top ? "yes" : "no");
    std::fflush(stdout);
  }
  if (cases > 0) {
    std::printf(
        "mean CPU: exhaustive %.2f s (OpenCV dft %.2f s: FFTW %.2fx), coarse to fine %.2f s "
        "(%.2fx the exhaustive; over every scale %.2f s, %.2fx)\n",
        cpu_e / cases, cpu_cv / cases, cpu_cv / cpu_e, cpu_c / cases, cpu_c / cpu_e, cpu_a / cases,
        cpu_a / cpu_e);
  }
  return 0;
}
