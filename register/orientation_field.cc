#include "register/orientation_field.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>
#include <memory>
#include <mutex>

#include <ceres/ceres.h>
#include <ceres/cubic_interpolation.h>
#include <fftw3.h>
#include <opencv2/imgproc.hpp>

namespace geoalign {

cv::Mat ComputeOrientationField(const cv::Mat& grey, const cv::Mat& mask, double gradient_sigma_px,
                                double tensor_sigma_px) {
  cv::Mat f;
  grey.convertTo(f, CV_32F);
  if (f.channels() != 1) cv::cvtColor(f, f, cv::COLOR_BGR2GRAY);
  if (gradient_sigma_px > 0) cv::GaussianBlur(f, f, cv::Size(0, 0), gradient_sigma_px);
  cv::Mat gx, gy;
  cv::Sobel(f, gx, CV_32F, 1, 0, 3, 0.125);
  cv::Sobel(f, gy, CV_32F, 0, 1, 3, 0.125);
  cv::Mat valid;
  if (!mask.empty()) {
    const int r = 2 + static_cast<int>(std::ceil(gradient_sigma_px));
    cv::erode(mask, valid,
              cv::getStructuringElement(cv::MORPH_RECT, cv::Size(2 * r + 1, 2 * r + 1)));
  }
  cv::Mat a = gx.mul(gx) - gy.mul(gy), b = 2 * gx.mul(gy), e = gx.mul(gx) + gy.mul(gy);
  if (!valid.empty()) {
    const cv::Mat invalid = valid == 0;
    a.setTo(0, invalid);
    b.setTo(0, invalid);
    e.setTo(0, invalid);
  }
  if (tensor_sigma_px > 0) {
    const cv::Size k(0, 0);
    cv::GaussianBlur(a, a, k, tensor_sigma_px);
    cv::GaussianBlur(b, b, k, tensor_sigma_px);
    cv::GaussianBlur(e, e, k, tensor_sigma_px);
  }
  // A floor on the energy: flat areas (water, fills) get short vectors rather
  // than amplified noise.
  const double mean_e = valid.empty() ? cv::mean(e)[0] : cv::mean(e, valid)[0];
  const float eps = static_cast<float>(1e-2 * mean_e + 1e-6);
  cv::Mat inv = 1.0f / (e + eps);
  cv::Mat planes[2] = {a.mul(inv), b.mul(inv)};
  if (!valid.empty()) {
    const cv::Mat invalid = valid == 0;
    planes[0].setTo(0, invalid);
    planes[1].setTo(0, invalid);
  }
  cv::Mat out;
  cv::merge(planes, 2, out);
  return out;
}

// ---- FFT correlation --------------------------------------------------------
//
// The field's two channels are real images: Re(ref conj(tpl)) summed over a
// placement is the sum of the channels' real correlations, so each channel
// has a real spectrum, half a complex one, and the product's inverse is real.
// A template's forward DFTs transform only its own rows (OpenCV's nonzeroRows;
// with FFTW, the rows' real DFTs then the columns' complex ones); the rest of
// the padded array is zero.

namespace {

// The real CCS spectrum of `m` (CV_32F) zero-padded to `size` at the origin.
cv::Mat PaddedSpectrum(const cv::Mat& m, cv::Size size) {
  cv::Mat padded = cv::Mat::zeros(size, CV_32F);
  const cv::Rect r(0, 0, std::min(m.cols, size.width), std::min(m.rows, size.height));
  m(r).copyTo(padded(r));
  cv::Mat spectrum;
  cv::dft(padded, spectrum, 0, r.height);
  return spectrum;
}

// FFTW's planner (plan creation and destruction) is not thread-safe; its
// execution on new arrays (fftwf_execute_dft*) is.
std::mutex& FftwPlannerMutex() {
  static std::mutex mu;
  return mu;
}

struct FftwFree {
  void operator()(void* p) const { fftwf_free(p); }
};
using FftwReals = std::unique_ptr<float[], FftwFree>;
using FftwComplexes = std::unique_ptr<fftwf_complex[], FftwFree>;
FftwReals AllocReals(size_t n) { return FftwReals(fftwf_alloc_real(n)); }
FftwComplexes AllocComplexes(size_t n) { return FftwComplexes(fftwf_alloc_complex(n)); }

}  // namespace

// Spectra nh x nwc (nwc = nw / 2 + 1 columns of the real DFT). A template's
// two channels: their rows' real DFTs interleaved (row y of the buffer is
// channel 0's spectrum row y, then channel 1's), then one in-place plan over
// the buffer's 2 nwc columns; the product; one real inverse.
struct FieldCorrelator::Fftw {
  int nw = 0, nh = 0, nwc = 0;
  unsigned flags = FFTW_MEASURE;
  FftwComplexes ref_c, ref_s;
  fftwf_plan columns = nullptr;
  fftwf_plan inverse = nullptr;
  std::mutex mu;
  std::map<int, fftwf_plan> rows;  // by template rows: 2 x rows real rows of nw

  Fftw(const std::vector<cv::Mat>& ref_planes, cv::Size dft, unsigned plan_flags)
      : nw(dft.width), nh(dft.height), nwc(dft.width / 2 + 1), flags(plan_flags) {
    const size_t n_real = static_cast<size_t>(nw) * nh, n_spec = static_cast<size_t>(nwc) * nh;
    FftwReals padded = AllocReals(n_real);
    FftwComplexes scratch = AllocComplexes(2 * n_spec), spec_out = AllocComplexes(n_spec);
    FftwReals real_out = AllocReals(n_real);
    ref_c = AllocComplexes(n_spec);
    ref_s = AllocComplexes(n_spec);
    std::lock_guard<std::mutex> lock(FftwPlannerMutex());
    // The reference's spectra, once: an estimated plan (it does not touch the
    // arrays while planning).
    fftwf_plan forward = fftwf_plan_dft_r2c_2d(nh, nw, padded.get(), spec_out.get(), FFTW_ESTIMATE);
    for (int c = 0; c < 2; ++c) {
      std::memset(padded.get(), 0, n_real * sizeof(float));
      const cv::Mat& m = ref_planes[c];
      for (int y = 0; y < std::min(m.rows, nh); ++y)
        std::memcpy(padded.get() + static_cast<size_t>(y) * nw, m.ptr<float>(y),
                    sizeof(float) * std::min(m.cols, nw));
      fftwf_execute_dft_r2c(forward, padded.get(), c == 0 ? ref_c.get() : ref_s.get());
    }
    fftwf_destroy_plan(forward);
    columns = fftwf_plan_many_dft(1, &nh, 2 * nwc, scratch.get(), nullptr, 2 * nwc, 1,
                                  scratch.get(), nullptr, 2 * nwc, 1, FFTW_FORWARD, flags);
    inverse = fftwf_plan_dft_c2r_2d(nh, nw, spec_out.get(), real_out.get(), flags);
    CV_Assert(columns && inverse);
  }
  ~Fftw() {
    std::lock_guard<std::mutex> lock(FftwPlannerMutex());
    fftwf_destroy_plan(columns);
    fftwf_destroy_plan(inverse);
    for (auto& [r, plan] : rows) fftwf_destroy_plan(plan);
  }
  Fftw(const Fftw&) = delete;
  Fftw& operator=(const Fftw&) = delete;

  fftwf_plan RowsPlan(int n) {
    std::lock_guard<std::mutex> lock(mu);
    auto it = rows.find(n);
    if (it != rows.end()) return it->second;
    FftwReals in = AllocReals(static_cast<size_t>(2 * n) * nw);
    FftwComplexes out = AllocComplexes(static_cast<size_t>(2 * n) * nwc);
    std::lock_guard<std::mutex> planner(FftwPlannerMutex());
    fftwf_plan plan = fftwf_plan_many_dft_r2c(1, &nw, 2 * n, in.get(), nullptr, 1, nw, out.get(),
                                              nullptr, 1, nwc, flags);
    CV_Assert(plan);
    rows.emplace(n, plan);
    return plan;
  }

  // The circular correlation of the template's channels against the
  // reference's, unnormalised (x nw nh), into `corr` (nh x nw).
  void Correlate(const cv::Mat& templ, float* corr) {
    const int n = std::min(templ.rows, nh), cols = std::min(templ.cols, nw);
    const fftwf_plan row_plan = RowsPlan(n);
    FftwReals in = AllocReals(static_cast<size_t>(2 * n) * nw);
    std::memset(in.get(), 0, sizeof(float) * 2 * n * nw);
    for (int y = 0; y < n; ++y) {
      const cv::Vec2f* t = templ.ptr<cv::Vec2f>(y);
      float* c0 = in.get() + static_cast<size_t>(2 * y) * nw;
      float* c1 = c0 + nw;
      for (int x = 0; x < cols; ++x) {
        c0[x] = t[x][0];
        c1[x] = t[x][1];
      }
    }
    const size_t stride = 2 * static_cast<size_t>(nwc);
    FftwComplexes spec = AllocComplexes(stride * nh);
    std::memset(spec.get() + stride * n, 0, sizeof(fftwf_complex) * stride * (nh - n));
    fftwf_execute_dft_r2c(row_plan, in.get(), spec.get());
    fftwf_execute_dft(columns, spec.get(), spec.get());
    FftwComplexes prod = AllocComplexes(static_cast<size_t>(nwc) * nh);
    for (int y = 0; y < nh; ++y) {
      const fftwf_complex* tc = spec.get() + stride * y;
      const fftwf_complex* ts = tc + nwc;
      const fftwf_complex* rc = ref_c.get() + static_cast<size_t>(nwc) * y;
      const fftwf_complex* rs = ref_s.get() + static_cast<size_t>(nwc) * y;
      fftwf_complex* p = prod.get() + static_cast<size_t>(nwc) * y;
      for (int x = 0; x < nwc; ++x) {  // r conj(t), both channels
        p[x][0] =
            rc[x][0] * tc[x][0] + rc[x][1] * tc[x][1] + rs[x][0] * ts[x][0] + rs[x][1] * ts[x][1];
        p[x][1] =
            rc[x][1] * tc[x][0] - rc[x][0] * tc[x][1] + rs[x][1] * ts[x][0] - rs[x][0] * ts[x][1];
      }
    }
    fftwf_execute_dft_c2r(inverse, prod.get(), corr);
  }
};

FieldCorrelator::FieldCorrelator(const cv::Mat& reference_field, cv::Size max_template,
                                 FftRoute route)
    : route_(route) {
  CV_Assert(reference_field.type() == CV_32FC2);
  ref_size_ = reference_field.size();
  dft_size_ = cv::Size(cv::getOptimalDFTSize(ref_size_.width + max_template.width),
                       cv::getOptimalDFTSize(ref_size_.height + max_template.height));
  std::vector<cv::Mat> p;
  cv::split(reference_field, p);
  if (route_ == FftRoute::kOpenCv) {
    ref_spectrum_c_ = PaddedSpectrum(p[0], dft_size_);
    ref_spectrum_s_ = PaddedSpectrum(p[1], dft_size_);
  } else {
    fftw_ = std::make_unique<Fftw>(p, dft_size_,
                                   route_ == FftRoute::kFftwMeasure ? FFTW_MEASURE : FFTW_ESTIMATE);
  }
  const cv::Mat e = p[0].mul(p[0]) + p[1].mul(p[1]);
  mean_energy_ = cv::mean(e)[0];
  energy_spectrum_ = PaddedSpectrum(e, dft_size_);
}

FieldCorrelator::~FieldCorrelator() = default;

// 1 / sqrt of the energy of the reference under a disc of `radius_px` centred
// on each pixel (floored).
cv::Mat FieldCorrelator::InverseRootEnergyUnderDisc(double radius_px) const {
  const long key = std::lround(radius_px * 4);
  std::lock_guard<std::mutex> lock(energy_mu_);
  auto it = energy_maps_.find(key);
  if (it != energy_maps_.end()) return it->second;
  // A disc centred at the origin (wrapped), so that index x sums x + d.
  cv::Mat disc = cv::Mat::zeros(dft_size_, CV_32F);
  const int r = static_cast<int>(std::ceil(radius_px));
  for (int dy = -r; dy <= r; ++dy) {
    for (int dx = -r; dx <= r; ++dx) {
      if (dx * dx + dy * dy > radius_px * radius_px) continue;
      const int x = (dx + dft_size_.width) % dft_size_.width,
                y = (dy + dft_size_.height) % dft_size_.height;
      disc.at<float>(y, x) = 1.0f;
    }
  }
  cv::Mat ds, prod, out;
  cv::dft(disc, ds);
  cv::mulSpectrums(energy_spectrum_, ds, prod, 0, true);
  cv::idft(prod, out, cv::DFT_SCALE | cv::DFT_REAL_OUTPUT, ref_size_.height);
  // 1 / sqrt(energy), floored where the reference under the disc is nearly
  // empty: the score's denominator, once per radius.
  const double floor_e = 0.25 * M_PI * radius_px * radius_px * mean_energy_;
  cv::Mat e = cv::max(out(cv::Rect(cv::Point(0, 0), ref_size_)), floor_e);
  cv::sqrt(e, e);
  cv::divide(1.0, e, e);
  energy_maps_[key] = e;
  return e;
}

cv::Mat FieldCorrelator::CorrelationOpenCv(const std::vector<cv::Mat>& tpl_planes) const {
  cv::Mat prod, prod_s, corr;
  cv::mulSpectrums(ref_spectrum_c_, PaddedSpectrum(tpl_planes[0], dft_size_), prod, 0, true);
  cv::mulSpectrums(ref_spectrum_s_, PaddedSpectrum(tpl_planes[1], dft_size_), prod_s, 0, true);
  prod += prod_s;
  cv::idft(prod, corr, cv::DFT_REAL_OUTPUT);
  return corr;
}

cv::Mat FieldCorrelator::Correlate(const cv::Mat& templ, const cv::Point2d& centre,
                                   double radius_px) const {
  CV_Assert(templ.type() == CV_32FC2);
  std::vector<cv::Mat> tpl_planes;
  cv::split(templ, tpl_planes);
  const double e_t =
      cv::sum(tpl_planes[0].mul(tpl_planes[0]) + tpl_planes[1].mul(tpl_planes[1]))[0];
  cv::Mat score(ref_size_, CV_32F, cv::Scalar(0));
  if (e_t <= 0) return score;
  cv::Mat corr;
  if (fftw_) {
    corr.create(dft_size_, CV_32F);
    fftw_->Correlate(templ, corr.ptr<float>(0));
  } else {
    corr = CorrelationOpenCv(tpl_planes);
  }
  const cv::Mat inv_root_e_r = InverseRootEnergyUnderDisc(radius_px);
  // Both routes' inverses are unscaled: 1 / (nw nh) here.
  const float inv_root_e_t =
      static_cast<float>(1.0 / (std::sqrt(e_t) * static_cast<double>(dft_size_.area())));
  const int cx = static_cast<int>(std::lround(centre.x)),
            cy = static_cast<int>(std::lround(centre.y));
  const int nw = dft_size_.width, nh = dft_size_.height;
  const int split = std::min(cx, ref_size_.width);  // x < split: the placement wraps
  for (int y = 0; y < ref_size_.height; ++y) {
    const int ty = ((y - cy) % nh + nh) % nh;
    const float* crow = corr.ptr<float>(ty);
    const float* erow = inv_root_e_r.ptr<float>(y);
    float* srow = score.ptr<float>(y);
    // |x - cx| < nw: the template lies inside the padding.
    for (int x = 0; x < split; ++x) srow[x] = crow[x - cx + nw] * erow[x] * inv_root_e_t;
    for (int x = split; x < ref_size_.width; ++x) srow[x] = crow[x - cx] * erow[x] * inv_root_e_t;
  }
  return score;
}

std::vector<FieldPeak> FindFieldPeaks(const cv::Mat& score, int count, double min_distance_px) {
  std::vector<FieldPeak> peaks;
  cv::Mat s = score.clone();
  for (int k = 0; k < count; ++k) {
    double mx;
    cv::Point loc;
    cv::minMaxLoc(s, nullptr, &mx, nullptr, &loc);
    if (!(mx > -1e30)) break;
    peaks.push_back({loc, mx});
    cv::circle(s, loc, static_cast<int>(std::ceil(min_distance_px)), cv::Scalar(-1e38), cv::FILLED);
  }
  return peaks;
}

// ---- dense agreement and alignment ------------------------------------------

namespace {

inline bool SampleBilinear(const cv::Mat& f, double x, double y, double* c, double* s) {
  if (x < 0 || y < 0 || x > f.cols - 1.001 || y > f.rows - 1.001) return false;
  const int x0 = static_cast<int>(x), y0 = static_cast<int>(y);
  const double ax = x - x0, ay = y - y0;
  const cv::Vec2f* r0 = f.ptr<cv::Vec2f>(y0);
  const cv::Vec2f* r1 = f.ptr<cv::Vec2f>(y0 + 1);
  const double w00 = (1 - ax) * (1 - ay), w10 = ax * (1 - ay), w01 = (1 - ax) * ay, w11 = ax * ay;
  *c = w00 * r0[x0][0] + w10 * r0[x0 + 1][0] + w01 * r1[x0][0] + w11 * r1[x0 + 1][0];
  *s = w00 * r0[x0][1] + w10 * r0[x0 + 1][1] + w01 * r1[x0][1] + w11 * r1[x0 + 1][1];
  return true;
}

struct FieldResidual {
  FieldResidual(const ceres::BiCubicInterpolator<ceres::Grid2D<float, 2>>* interp, double x,
                double y, double c, double s)
      : interp_(interp), x_(x), y_(y), c_(c), s_(s) {}
  template <typename T>
  bool operator()(const T* p, T* r) const {
    // reference = [a -b; b a] template + (tx, ty)
    const T X = p[0] * x_ - p[1] * y_ + p[2];
    const T Y = p[1] * x_ + p[0] * y_ + p[3];
    T f[2];
    interp_->Evaluate(Y, X, f);
    const T n2 = p[0] * p[0] + p[1] * p[1];
    const T c2 = (p[0] * p[0] - p[1] * p[1]) / n2;  // cos 2 angle
    const T s2 = T(2.0) * p[0] * p[1] / n2;         // sin 2 angle
    r[0] = f[0] - (c2 * c_ - s2 * s_);
    r[1] = f[1] - (s2 * c_ + c2 * s_);
    return true;
  }
  const ceres::BiCubicInterpolator<ceres::Grid2D<float, 2>>* interp_;
  double x_, y_, c_, s_;
};

}  // namespace

double FieldAgreement(const cv::Mat& templ, const cv::Mat& reference,
                      const Sim2& reference_from_template, int* num_samples, int* num_agreeing) {
  const int stride = std::max(1, static_cast<int>(std::sqrt(templ.total() / 60000.0)));
  const Eigen::Matrix2d A = reference_from_template.LinearPart();
  const double c2 = std::cos(2 * reference_from_template.angle_rad),
               s2 = std::sin(2 * reference_from_template.angle_rad);
  const double cos_agree = std::cos(2 * 25.0 * M_PI / 180.0);
  // Sums for the correlation about the means: a dominant orientation shared
  // by both sides (shadows of one sun, crop rows, canopy) agrees at any
  // place, and must not count.
  double num = 0, et = 0, er = 0, tcs = 0, tss = 0, rcs = 0, rss = 0;
  int count = 0, n = 0, agree = 0;
  for (int y = 0; y < templ.rows; y += stride) {
    const cv::Vec2f* row = templ.ptr<cv::Vec2f>(y);
    for (int x = 0; x < templ.cols; x += stride) {
      const double tc0 = row[x][0], ts0 = row[x][1];
      const double tm2 = tc0 * tc0 + ts0 * ts0;
      if (tm2 <= 1e-8) continue;
      const Eigen::Vector2d X = A * Eigen::Vector2d(x, y) + reference_from_template.translation;
      double rc, rs;
      if (!SampleBilinear(reference, X.x(), X.y(), &rc, &rs)) continue;
      const double tc = c2 * tc0 - s2 * ts0, ts = s2 * tc0 + c2 * ts0;
      const double dot = rc * tc + rs * ts;
      const double rm2 = rc * rc + rs * rs;
      num += dot;
      et += tm2;
      er += rm2;
      tcs += tc;
      tss += ts;
      rcs += rc;
      rss += rs;
      ++count;
      if (tm2 > 0.04 && rm2 > 0.04) {
        ++n;
        if (dot > cos_agree * std::sqrt(tm2 * rm2)) ++agree;
      }
    }
  }
  // Counts of template pixels (the stride's samples stand for stride^2 each).
  if (num_samples) *num_samples = n * stride * stride;
  if (num_agreeing) *num_agreeing = agree * stride * stride;
  if (count < 2) return 0.0;
  const double cov = num - (tcs * rcs + tss * rss) / count;
  const double vt = et - (tcs * tcs + tss * tss) / count, vr = er - (rcs * rcs + rss * rss) / count;
  return vt > 0 && vr > 0 ? cov / std::sqrt(vt * vr) : 0.0;
}

FieldAlignment AlignFields(const cv::Mat& templ, const cv::Mat& reference, const Sim2& initial,
                           const FieldAlignOptions& o) {
  FieldAlignment out;
  CV_Assert(templ.type() == CV_32FC2 && reference.type() == CV_32FC2 && reference.isContinuous());
  // Samples: coherent template pixels on a regular grid (spatially even).
  const double min_m2 = o.min_coherence * o.min_coherence;
  int eligible = 0;
  for (int y = 0; y < templ.rows; ++y) {
    const cv::Vec2f* row = templ.ptr<cv::Vec2f>(y);
    for (int x = 0; x < templ.cols; ++x)
      eligible += row[x][0] * row[x][0] + row[x][1] * row[x][1] >= min_m2;
  }
  if (eligible < 50) return out;
  const int stride =
      std::max(1, static_cast<int>(std::ceil(std::sqrt(eligible / double(o.max_samples)))));
  ceres::Grid2D<float, 2> grid(reference.ptr<float>(), 0, reference.rows, 0, reference.cols);
  ceres::BiCubicInterpolator<ceres::Grid2D<float, 2>> interp(grid);
  const Eigen::Matrix2d A = initial.LinearPart();
  double p[4] = {A(0, 0), A(1, 0), initial.translation.x(), initial.translation.y()};
  ceres::Problem::Options po;
  po.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(po);
  ceres::HuberLoss loss(o.huber);
  int n = 0;
  for (int y = 0; y < templ.rows; y += stride) {
    const cv::Vec2f* row = templ.ptr<cv::Vec2f>(y);
    for (int x = 0; x < templ.cols; x += stride) {
      if (row[x][0] * row[x][0] + row[x][1] * row[x][1] < min_m2) continue;
      problem.AddResidualBlock(new ceres::AutoDiffCostFunction<FieldResidual, 2, 4>(
                                   new FieldResidual(&interp, x, y, row[x][0], row[x][1])),
                               &loss, p);
      ++n;
    }
  }
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::DENSE_NORMAL_CHOLESKY;
  so.max_num_iterations = o.max_iterations;
  so.num_threads = 1;
  so.logging_type = ceres::SILENT;
  so.minimizer_progress_to_stdout = false;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  const double scale = std::hypot(p[0], p[1]);
  if (!summary.IsSolutionUsable() || !(scale > 0) || !std::isfinite(p[2]) || !std::isfinite(p[3]))
    return out;
  out.reference_from_template = Sim2(scale, std::atan2(p[1], p[0]), Eigen::Vector2d(p[2], p[3]));
  out.agreement = FieldAgreement(templ, reference, out.reference_from_template, &out.num_samples,
                                 &out.num_agreeing);
  out.rms = n ? std::sqrt(2.0 * summary.final_cost / n) : 0;
  out.sample_stride = stride;
  if (n > 2) {
    ceres::Covariance::Options co;
    co.algorithm_type = ceres::DENSE_SVD;
    ceres::Covariance cov(co);
    const std::vector<std::pair<const double*, const double*>> blocks = {{p, p}};
    Eigen::Matrix<double, 4, 4, Eigen::RowMajor> c;
    if (cov.Compute(blocks, &problem) && cov.GetCovarianceBlock(p, p, c.data())) {
      out.covariance = c * (2.0 * summary.final_cost / (2.0 * n - 4));
      out.has_covariance = out.covariance.allFinite();
    }
  }
  out.success = true;
  return out;
}

}  // namespace geoalign
