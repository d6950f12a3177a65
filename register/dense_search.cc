#include "register/dense_search.h"

#include <algorithm>
#include <cmath>
#include <set>
#include <utility>

#include <opencv2/imgproc.hpp>

#include "core/cancel.h"
#include "core/timer.h"
#include "register/image_util.h"
#include "register/index_cache.h"

namespace geoalign {

namespace {

// The satellite window `crop_full` at factor f (an integer power of two):
// grey and validity mask.
void ReadLevel(const RasterSource& sat, const cv::Rect& crop_full, int f, cv::Mat* grey,
               cv::Mat* mask) {
  const int w = std::max(1, crop_full.width / f), h = std::max(1, crop_full.height / f);
  const RasterWindow win = sat.Read(crop_full.x, crop_full.y, w * f, h * f, w, h);
  *grey = GreyOf(MatFromImageU8(win.image));
  *mask = win.mask.empty() ? cv::Mat() : MatFromImageU8(win.mask);
  if (!mask->empty()) cv::threshold(*mask, *mask, 127, 255, cv::THRESH_BINARY);
}

}  // namespace

const DenseLevelCache::Level& DenseLevelCache::Get(int level, const cv::Rect& region_in,
                                                   double tensor_sigma_px, int max_template_px,
                                                   FftRoute route) {
  const cv::Rect all(0, 0, satellite_.Width(), satellite_.Height());
  const cv::Rect region = region_in.empty() ? all : (region_in & all);
  const auto key = std::make_tuple(level, region.x, region.y, region.width, region.height,
                                   static_cast<int>(std::lround(tensor_sigma_px * 100)),
                                   max_template_px, static_cast<int>(route));
  std::lock_guard<std::mutex> lock(mu_);
  auto it = levels_.find(key);
  if (it != levels_.end()) return *it->second;
  auto lv = std::make_unique<Level>();
  lv->level = level;
  lv->region_full = region;
  const std::string name = RegionName("field", level, region) + "_s" +
                           std::to_string(std::lround(tensor_sigma_px * 100));
  if (!disk_ || !disk_->LoadMat(name, &lv->field) || lv->field.type() != CV_32FC2) {
    const Stopwatch built;
    const int f = 1 << level;
    cv::Rect crop(region.x, region.y, (region.width + f - 1) / f * f,
                  (region.height + f - 1) / f * f);
    cv::Mat grey, mask;
    ReadLevel(satellite_, crop, f, &grey, &mask);
    lv->field = ComputeOrientationField(grey, mask, 1.0, tensor_sigma_px);
    if (disk_) disk_->SaveMat(name, lv->field, built.Seconds());
  }
  lv->correlator = std::make_unique<FieldCorrelator>(
      lv->field, cv::Size(max_template_px, max_template_px), route);
  return *levels_.emplace(key, std::move(lv)).first->second;
}

namespace {

// The best candidates of a list sorted by significance that are distinct poses,
// and the best of every octave of scale that has none among them.
std::vector<DenseCandidate> DistinctCandidates(const std::vector<DenseCandidate>& found,
                                               const Eigen::Vector2d& qc, double qd,
                                               const DenseSearchOptions& o) {
  // Distinct poses: another place, rotation or scale hypothesis. Peaks of one
  // place at neighbouring scale hypotheses stay apart: the search level
  // changes between them, and the significance's radius factor with it, so
  // the best-ranked of them is not always the one nearest the true scale, and
  // the refinement's basin does not reach a scale 10-20% off.
  const double same_scale = std::sqrt(o.scale_step);
  auto duplicates = [&](const DenseCandidate& c, const DenseCandidate& d) {
    const double tol = std::max(2.0 * (1 << d.level), 0.15 * d.satellite_from_query.scale * qd);
    const double ratio = c.scale / d.scale;
    return (c.satellite_from_query * qc - d.satellite_from_query * qc).norm() <= tol &&
           std::abs(WrapDegrees180(c.rotation_deg - d.rotation_deg)) <= 1.5 * o.rotation_step_deg &&
           ratio < same_scale && ratio > 1.0 / same_scale;
  };
  std::vector<DenseCandidate> distinct;
  std::vector<bool> taken(found.size(), false);
  for (size_t i = 0; i < found.size() && static_cast<int>(distinct.size()) < o.candidates; ++i) {
    bool dup = false;
    for (const DenseCandidate& d : distinct) dup = dup || duplicates(found[i], d);
    if (!dup) {
      distinct.push_back(found[i]);
      taken[i] = true;
    }
  }
  // Every octave of scale keeps its best pose: small footprints have small
  // templates, whose significance is lower at the right place than that of
  // larger wrong ones; the refinement at full detail decides.
  std::map<int, bool> octave_has;
  for (const DenseCandidate& d : distinct)
    octave_has[static_cast<int>(std::floor(std::log2(d.scale)))] = true;
  for (size_t i = 0; i < found.size(); ++i) {
    const int octave = static_cast<int>(std::floor(std::log2(found[i].scale)));
    if (taken[i] || octave_has[octave]) continue;
    octave_has[octave] = true;
    distinct.push_back(found[i]);
  }
  return distinct;
}

}  // namespace

namespace {

// One scale hypothesis prepared for the search: its level, the query resampled
// to it, and the template's disc.
struct ScalePlan {
  double scale = 0;
  int level = 0;
  const DenseLevelCache::Level* lv = nullptr;
  cv::Mat work, work_mask, disc;
  Eigen::Vector2d wc = Eigen::Vector2d::Zero();
  double radius = 0;
  int rc = 0, side = 0;
  Sim2 full_from_level, work_from_query;
};

// The plan of scale `s`, or false when it cannot be searched at `o`'s
// template size (the footprint too small or too large for the level).
bool PlanScale(const cv::Mat& query_grey, const cv::Mat& query_mask, const cv::Rect& region,
               double s, const DenseSearchOptions& o, DenseLevelCache* cache, ScalePlan* plan) {
  const double qd = std::min(query_grey.cols, query_grey.rows);  // inscribed disc, query px
  const int max_template = static_cast<int>(2 * o.template_px) + 8;
  int min_level = 0;
  while (double(region.width) * region.height / std::pow(4.0, min_level) > o.max_megapixels * 1e6)
    ++min_level;
  int level = static_cast<int>(std::floor(std::log2(s * qd / o.template_px)));
  level = std::max({level, min_level, 0});
  // A footprint the megapixel cap's level leaves under half the template is
  // searched one level finer (4x the megapixels, no more): without it, the
  // smallest footprint found in a 1530 px raster was about 128 px across,
  // whatever the render. Only these few smallest scales pay for the finer
  // level's correlations.
  if (level == min_level && level > 0 && s * qd / (1 << level) < 0.5 * o.template_px) --level;
  const int f = 1 << level;
  if (region.width / f < 16 || region.height / f < 16) return false;
  const double qf = s / f;  // work (level-resolution query) px per query px
  const double diameter = qd * qf;
  if (diameter < 0.5 * o.template_px || diameter > max_template - 6) return false;
  plan->scale = s;
  plan->level = level;
  plan->lv = &cache->Get(level, region, o.tensor_sigma_px, max_template,
                         o.fftw ? FftRoute::kFftwEstimate : FftRoute::kOpenCv);
  plan->work = ResizeArea(query_grey, qf);  // area average, or linear when enlarging
  plan->work_mask = ResizeArea(
      query_mask.empty() ? cv::Mat(query_grey.size(), CV_8U, cv::Scalar(255)) : query_mask, qf,
      cv::INTER_NEAREST);
  plan->wc = Eigen::Vector2d((plan->work.cols - 1) / 2.0, (plan->work.rows - 1) / 2.0);
  plan->radius = diameter / 2.0;
  plan->rc = static_cast<int>(std::ceil(plan->radius)) + 1;
  plan->side = 2 * plan->rc + 1;
  plan->disc = cv::Mat::zeros(plan->side, plan->side, CV_8U);
  cv::circle(plan->disc, cv::Point(plan->rc, plan->rc), static_cast<int>(std::floor(plan->radius)),
             cv::Scalar(255), cv::FILLED);
  plan->full_from_level =
      FullFromLevel(f, Eigen::Vector2d(plan->lv->region_full.x, plan->lv->region_full.y));
  plan->work_from_query = ResizedFromFull(qf);
  return true;
}

// The peaks of one rotation hypothesis at a planned scale, appended to *found.
void SearchRotation(const ScalePlan& pl, double rot, const DenseSearchOptions& o,
                    std::vector<DenseCandidate>* found, std::mutex* mu) {
  const double a = RadFromDeg(-rot);  // pixel-frame angle of satellite_from_query
  const double ca = std::cos(a), sa = std::sin(a);
  const Eigen::Vector2d& wc = pl.wc;
  const int rc = pl.rc;
  // template = R(a) (work - wc) + (rc, rc)
  cv::Mat M = (cv::Mat_<double>(2, 3) << ca, -sa, rc - (ca * wc.x() - sa * wc.y()), sa, ca,
               rc - (sa * wc.x() + ca * wc.y()));
  cv::Mat tg, tm;
  cv::warpAffine(pl.work, tg, M, cv::Size(pl.side, pl.side), cv::INTER_LINEAR,
                 cv::BORDER_REPLICATE);
  cv::warpAffine(pl.work_mask, tm, M, cv::Size(pl.side, pl.side), cv::INTER_NEAREST,
                 cv::BORDER_CONSTANT, cv::Scalar(0));
  cv::bitwise_and(tm, pl.disc, tm);
  if (cv::countNonZero(tm) < 0.3 * M_PI * pl.radius * pl.radius) return;
  cv::Mat field = ComputeOrientationField(tg, tm, 1.0, o.tensor_sigma_px);
  // Zero mean inside the disc: a dominant orientation (one sun's
  // shadows, crop rows) then correlates with nothing in particular.
  {
    cv::Mat valid;  // where ComputeOrientationField left the field (the mask eroded by 3 px)
    cv::erode(tm, valid, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(7, 7)));
    const cv::Scalar mean = cv::mean(field, valid);
    cv::subtract(field, cv::Scalar(mean[0], mean[1]), field, valid);
  }
  const cv::Mat score = pl.lv->correlator->Correlate(field, cv::Point2d(rc, rc), pl.radius);
  const std::vector<FieldPeak> peaks =
      FindFieldPeaks(score, o.peaks_per_hypothesis, 0.5 * pl.radius);
  std::lock_guard<std::mutex> lock(*mu);
  for (const FieldPeak& p : peaks) {
    DenseCandidate c;
    const Eigen::Vector2d at(p.location.x, p.location.y);
    const Sim2 rotation(1.0, a, Eigen::Vector2d::Zero());
    const Sim2 level_from_work(1.0, a, at - rotation * wc);
    c.satellite_from_query = pl.full_from_level * level_from_work * pl.work_from_query;
    c.score = p.score;
    c.significance = p.score * pl.radius / (2.0 * std::max(0.5, o.tensor_sigma_px));
    c.level = pl.level;
    c.rotation_deg = rot;
    c.scale = pl.scale;
    found->push_back(c);
  }
}

// The (scale index, rotation index) hypotheses of `wanted` searched at `o`,
// every peak found, sorted by significance. Both cores share the hypotheses.
std::vector<DenseCandidate> SearchHypotheses(const cv::Mat& query_grey, const cv::Mat& query_mask,
                                             const cv::Rect& region,
                                             const std::vector<double>& scales,
                                             const std::vector<double>& rotations_deg,
                                             const std::vector<std::pair<int, int>>& wanted,
                                             const DenseSearchOptions& o, DenseLevelCache* cache) {
  std::map<int, ScalePlan> plans;  // by scale index; absent: not searchable
  std::vector<std::pair<const ScalePlan*, double>> jobs;
  for (const auto& [si, ri] : wanted) {
    auto it = plans.find(si);
    if (it == plans.end()) {
      ThrowIfInterrupted("the dense search's scales");
      ScalePlan plan;
      if (!PlanScale(query_grey, query_mask, region, scales[si], o, cache, &plan))
        plan.lv = nullptr;
      it = plans.emplace(si, std::move(plan)).first;
    }
    if (it->second.lv) jobs.emplace_back(&it->second, rotations_deg[ri]);
  }
  std::vector<DenseCandidate> found;
  std::mutex mu;
  cv::parallel_for_(cv::Range(0, static_cast<int>(jobs.size())), [&](const cv::Range& range) {
    for (int k = range.start; k < range.end; ++k) {
      if (InterruptRequested()) return;  // thrown after the loop (not through OpenCV's threads)
      SearchRotation(*jobs[k].first, jobs[k].second, o, &found, &mu);
    }
  });
  ThrowIfInterrupted("the dense search's rotations");
  std::sort(found.begin(), found.end(), [](const DenseCandidate& a, const DenseCandidate& b) {
    if (a.significance != b.significance) return a.significance > b.significance;
    return std::tie(a.scale, a.rotation_deg) < std::tie(b.scale, b.rotation_deg);  // deterministic
  });
  return found;
}

// The fine grid's hypotheses within one step (rotation, scale) of each coarse
// candidate. The coarse grid is every other index of both lists; `wrap`: the
// rotations are a full sweep.
std::vector<std::pair<int, int>> AroundCandidates(const std::vector<DenseCandidate>& coarse,
                                                  const std::vector<double>& scales,
                                                  const std::vector<double>& rotations_deg,
                                                  bool wrap) {
  const int ns = static_cast<int>(scales.size()), nr = static_cast<int>(rotations_deg.size());
  std::set<std::pair<int, int>> wanted;
  for (const DenseCandidate& c : coarse) {
    int si = 0, ri = 0;
    for (int i = 0; i < ns; ++i)
      if (std::abs(std::log(scales[i] / c.scale)) < std::abs(std::log(scales[si] / c.scale)))
        si = i;
    for (int i = 0; i < nr; ++i)
      if (std::abs(WrapDegrees180(rotations_deg[i] - c.rotation_deg)) <
          std::abs(WrapDegrees180(rotations_deg[ri] - c.rotation_deg)))
        ri = i;
    for (int ds = -1; ds <= 1; ++ds) {
      for (int dr = -1; dr <= 1; ++dr) {
        const int s = si + ds;
        int r = ri + dr;
        if (wrap) r = (r + nr) % nr;
        if (s >= 0 && s < ns && r >= 0 && r < nr) wanted.emplace(s, r);
      }
    }
  }
  return {wanted.begin(), wanted.end()};
}

}  // namespace

std::vector<DenseCandidate> DenseSearch(const cv::Mat& query_grey_in, const cv::Mat& query_mask,
                                        const RasterSource& sat, const cv::Rect& region_in,
                                        const std::vector<double>& scales,
                                        const std::vector<double>& rotations_deg,
                                        const DenseSearchOptions& o, DenseLevelCache* cache) {
  const cv::Mat query_grey = GreyOf(query_grey_in);
  const cv::Rect all(0, 0, sat.Width(), sat.Height());
  const cv::Rect region = region_in.empty() ? all : (region_in & all);
  if (region.empty()) return {};
  const double qd = std::min(query_grey.cols, query_grey.rows);
  const Eigen::Vector2d qc((query_grey.cols - 1) / 2.0, (query_grey.rows - 1) / 2.0);
  const int ns = static_cast<int>(scales.size()), nr = static_cast<int>(rotations_deg.size());
  // Coarse to fine covers the scales whose footprint spans at least
  // coarse_min_footprint x template_px satellite pixels (a contiguous range at
  // the top: the scales ascend); the smaller ones are searched exhaustively.
  int first_coarse = ns;
  if (o.coarse_to_fine) {
    while (first_coarse > 0 &&
           scales[first_coarse - 1] * qd >= o.coarse_min_footprint * o.template_px)
      --first_coarse;
  }
  const bool ascending = std::is_sorted(scales.begin(), scales.end());
  std::set<std::pair<int, int>> wanted_set;
  if (o.coarse_to_fine && ascending && nr >= 6 && ns - first_coarse >= 3) {
    // The coarse grid (every other rotation and scale) at half the resolution.
    DenseSearchOptions coarse = o;
    coarse.template_px = o.template_px / 2;
    coarse.max_megapixels = o.max_megapixels / 4;
    coarse.rotation_step_deg = 2 * o.rotation_step_deg;
    coarse.scale_step = o.scale_step * o.scale_step;
    std::vector<std::pair<int, int>> coarse_grid;
    for (int si = first_coarse; si < ns; si += 2)
      for (int ri = 0; ri < nr; ri += 2) coarse_grid.emplace_back(si, ri);
    const std::vector<DenseCandidate> picked =
        DistinctCandidates(SearchHypotheses(query_grey, query_mask, region, scales, rotations_deg,
                                            coarse_grid, coarse, cache),
                           qc, qd, coarse);
    // A full sweep wraps around (its last rotation one step before its first).
    const bool wrap =
        std::abs(WrapDegrees180(rotations_deg[nr - 1] + o.rotation_step_deg - rotations_deg[0])) <
        1e-6;
    for (const auto& h : AroundCandidates(picked, scales, rotations_deg, wrap))
      wanted_set.insert(h);
  } else {
    first_coarse = ns;
  }
  for (int si = 0; si < first_coarse; ++si)
    for (int ri = 0; ri < nr; ++ri) wanted_set.emplace(si, ri);
  const std::vector<std::pair<int, int>> wanted(wanted_set.begin(), wanted_set.end());
  return DistinctCandidates(
      SearchHypotheses(query_grey, query_mask, region, scales, rotations_deg, wanted, o, cache), qc,
      qd, o);
}

DenseRefinement RefineDense(const cv::Mat& query_grey_in, const cv::Mat& query_mask,
                            const RasterSource& sat, const Sim2& initial, double target_diameter_px,
                            double tensor_sigma_px, const FieldAlignOptions& options) {
  DenseRefinement out;
  const cv::Mat query_grey = GreyOf(query_grey_in);
  const int qw = query_grey.cols, qh = query_grey.rows;
  const double s = initial.scale;
  const double qd = std::min(qw, qh);
  int level = std::max(0, static_cast<int>(std::floor(std::log2(s * qd / target_diameter_px))));
  while (s / (1 << level) > 1.0001) ++level;  // never finer than the query's detail
  const cv::Rect2d fp = FootprintBounds(initial, qw, qh);
  const double x0 = fp.x, y0 = fp.y, x1 = fp.x + fp.width, y1 = fp.y + fp.height;
  const double margin = 0.1 * std::max(x1 - x0, y1 - y0) + 8.0 * (1 << level);
  while (std::max(x1 - x0, y1 - y0) + 2 * margin > 1400.0 * (1 << level))
    ++level;  // crop <= ~1400 px
  const int f = 1 << level;
  const cv::Rect all(0, 0, sat.Width(), sat.Height());
  cv::Rect crop = cv::Rect(cv::Point(static_cast<int>(std::floor(x0 - margin)),
                                     static_cast<int>(std::floor(y0 - margin))),
                           cv::Point(static_cast<int>(std::ceil(x1 + margin)),
                                     static_cast<int>(std::ceil(y1 + margin)))) &
                  all;
  if (crop.width < 16 * f || crop.height < 16 * f) return out;
  crop.width = crop.width / f * f;
  crop.height = crop.height / f * f;
  cv::Mat sg, sm;
  ReadLevel(sat, crop, f, &sg, &sm);
  const cv::Mat ref = ComputeOrientationField(sg, sm, 1.0, tensor_sigma_px);
  const double qf = s / f;
  cv::Mat work = ResizeArea(query_grey, qf);
  cv::Mat work_mask =
      query_mask.empty() ? cv::Mat() : ResizeArea(query_mask, qf, cv::INTER_NEAREST);
  const cv::Mat templ = ComputeOrientationField(work, work_mask, 1.0, tensor_sigma_px);
  const Sim2 full_from_crop = FullFromLevel(f, Eigen::Vector2d(crop.x, crop.y));
  const Sim2 work_from_query = ResizedFromFull(qf);
  const Sim2 init = full_from_crop.Inverse() * initial * work_from_query.Inverse();
  const FieldAlignment a = AlignFields(templ, ref, init, options);
  if (!a.success) return out;
  out.success = true;
  out.satellite_from_query = full_from_crop * a.reference_from_template * work_from_query;
  out.agreement = a.agreement;
  out.significance =
      a.agreement *
      std::sqrt(std::max(0, a.num_samples) /
                (4 * M_PI * std::max(0.5, tensor_sigma_px) * std::max(0.5, tensor_sigma_px)));
  out.num_samples = a.num_samples;
  out.num_agreeing = a.num_agreeing;
  out.rms = a.rms;
  out.level_factor = f;
  if (a.has_covariance) {
    const double sigma = std::max(0.5, tensor_sigma_px);
    const double per_independent =
        std::max(1.0, 4 * M_PI * sigma * sigma / (a.sample_stride * a.sample_stride));
    out.uncertainty = PropagateSimilarityCovariance(
        a.covariance * per_independent, a.reference_from_template,
        work_from_query * Eigen::Vector2d((qw - 1) / 2.0, (qh - 1) / 2.0));
    out.uncertainty.point_sigma_px *= f;  // level pixels -> satellite pixels
  }
  return out;
}

DenseRefinement RefineDenseCoarseToFine(const cv::Mat& query_grey, const cv::Mat& query_mask,
                                        const RasterSource& sat, const Sim2& initial,
                                        const FieldAlignOptions& options) {
  const DenseRefinement coarse =
      RefineDense(query_grey, query_mask, sat, initial, 160, 2.0, options);
  const DenseRefinement fine =
      RefineDense(query_grey, query_mask, sat,
                  coarse.success ? coarse.satellite_from_query : initial, 512, 1.5, options);
  return fine.success ? fine : coarse;
}

}  // namespace geoalign
