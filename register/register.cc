#include "register/register.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <mutex>
#include <sstream>
#include <tuple>

#include <opencv2/imgproc.hpp>

#include "core/log.h"
#include "core/umeyama.h"
#include "register/image_util.h"
#include "register/similarity_fit.h"

namespace geoalign {

namespace {

using Clock = std::chrono::steady_clock;
double Seconds(Clock::time_point a) {
  return std::chrono::duration<double>(Clock::now() - a).count();
}

// OpenCV keypoint angles grow clockwise on screen (y down): the orientation
// difference satellite - query of a true match is AngleSign * rotation_deg
// (rotation_deg counter-clockwise). Checked per detector by the tests.
double AngleSign(FeatureType t) { return -1.0; }

// rotation_deg (CCW on screen) of a pixel-frame similarity (y down).
double RotationDegOf(const Sim2& s) { return WrapDegrees360(-DegFromRad(s.angle_rad)); }

cv::Mat ToCvMatAffine(const Sim2& s) {
  const Eigen::Matrix<double, 2, 3> m = s.ToMatrix2x3();
  cv::Mat out(2, 3, CV_64F);
  for (int r = 0; r < 2; ++r)
    for (int c = 0; c < 3; ++c) out.at<double>(r, c) = m(r, c);
  return out;
}

double ConvexHullArea(const std::vector<Eigen::Vector2d>& pts) {
  if (pts.size() < 3) return 0;
  std::vector<cv::Point2f> p, hull;
  for (const auto& v : pts) p.emplace_back(static_cast<float>(v.x()), static_cast<float>(v.y()));
  cv::convexHull(p, hull);
  return hull.size() >= 3 ? cv::contourArea(hull) : 0.0;
}

// Are two hypotheses the same answer (same place, rotation and scale)?
bool SameAnswer(const Sim2& a, const Sim2& b, const Eigen::Vector2d& query_center, double tol_px) {
  if ((a * query_center - b * query_center).norm() > tol_px) return false;
  if (std::abs(WrapDegrees180(DegFromRad(a.angle_rad - b.angle_rad))) > 12) return false;
  const double r = a.scale / b.scale;
  return r < 1.25 && r > 0.8;
}

// How far b moves a qw x qh query from where a puts it: the most at its
// corners and centre (satellite px).
double LargestMove(const Sim2& a, const Sim2& b, int qw, int qh) {
  double d = 0;
  for (const Eigen::Vector2d& q : {Eigen::Vector2d((qw - 1) / 2.0, (qh - 1) / 2.0), Eigen::Vector2d(0, 0),
                                   Eigen::Vector2d(qw - 1, 0), Eigen::Vector2d(0, qh - 1),
                                   Eigen::Vector2d(qw - 1, qh - 1)}) {
    d = std::max(d, (a * q - b * q).norm());
  }
  return d;
}

// Ranking score of a verified hypothesis: inliers weighted by the dense agreement.
double HypothesisScore(int inliers, double dense, double floor) {
  return inliers * std::max(dense, floor);
}

// The gate's verdict from its terms (each 0.5 at its threshold): the least
// term is the confidence, and the answer is ok when it reaches min_confidence.
// Writes the terms, confidence and status (clearing the reason when ok);
// returns the least term's name, for the reason.
std::string GateVerdict(const std::map<std::string, double>& terms, double min_confidence,
                        RegistrationReport* r) {
  double conf = 1.0;
  std::string worst;
  for (const auto& [k, v] : terms) {
    if (v < conf) {
      conf = v;
      worst = k;
    }
  }
  r->confidence = conf;
  for (const auto& [k, v] : terms) r->confidence_terms[k] = v;
  r->status = conf >= min_confidence ? "ok" : "rejected";
  if (r->ok()) r->reason.clear();
  return worst;
}

struct QueryLevel {
  double factor = 1;  // working pixels per query pixel
  cv::Mat grey;
  cv::Mat mask;
  FeatureSet features;
};

// The outcome of the verification of one hypothesis at full detail.
struct FineResult {
  bool success = false;
  Sim2 satellite_from_query;
  int num_matches = 0;
  int num_inliers = 0;
  double rms_sat_px = 0;      // satellite pixels (full resolution)
  double rms_crop_px = 0;     // crop pixels
  double crop_factor = 1;     // satellite pixels per crop pixel
  double second_place_ratio = 0;  // by score (inliers x dense)
  double dense_score = 0;
  std::vector<Correspondence> inliers;
};

class Registrar {
 public:
  Registrar(const ImageU8& query, const ImageU8& query_mask, SatelliteIndex* index,
            const RegistrationHints& hints, const RegisterOptions& options,
            const ProgressCallback& progress)
      : index_(*index), sat_(index->raster()), hints_(hints), o_(options), progress_(progress) {
    cv::Mat q = MatFromImageU8(query);
    if (q.channels() == 4) cv::cvtColor(q, q, cv::COLOR_BGRA2BGR);
    query_bgr_ = q;
    query_grey_ = GreyOf(q);
    if (!query_mask.empty()) {
      query_mask_ = GreyOf(MatFromImageU8(query_mask));
      cv::threshold(query_mask_, query_mask_, 127, 255, cv::THRESH_BINARY);
    }
    query_center_ = Eigen::Vector2d((q.cols - 1) / 2.0, (q.rows - 1) / 2.0);
    valid_area_ = query_mask_.empty() ? static_cast<double>(q.total())
                                      : static_cast<double>(cv::countNonZero(query_mask_));
  }

  RegistrationReport Run();

 private:
  const QueryLevel& QueryAt(double factor);
  // The query's mask without its darkest o_.fields_dark_fraction (computed once).
  const cv::Mat& LitMask();
  std::vector<double> ScaleHypotheses() const;
  std::vector<double> SectorCentres() const;
  double SectorHalfWidth() const;
  bool PlausibleScale(double s) const;
  // How far two fits of one answer may lie apart (satellite px) at scale s:
  // max_polish_shift_px, and at least 1.5 query px.
  double MaxFitShift(double s) const { return std::max(o_.max_polish_shift_px, 1.5 * s); }
  bool InsidePrior(const Sim2& m, double slack_px) const;
  void Search(RegistrationReport* report);
  void DenseStage(RegistrationReport* report);
  FineResult Verify(const Sim2& satellite_from_query, double radius_sat_px,
                    double angular_tolerance_rad);

  SatelliteIndex& index_;
  const RasterSource& sat_;
  const RegistrationHints& hints_;
  const RegisterOptions& o_;
  const ProgressCallback& progress_;
  cv::Mat query_bgr_, query_grey_, query_mask_;
  std::optional<cv::Mat> lit_mask_;
  Eigen::Vector2d query_center_;
  double valid_area_ = 0;
  std::map<long, QueryLevel> query_levels_;
  std::map<std::string, double> timings_;

  struct Candidate {
    Sim2 model;
    int inliers = 0;
    double rms_level_px = 0;
    double level_factor = 1;
    int hypothesis = -1;
  };
  std::vector<Candidate> candidates_;
};

const QueryLevel& Registrar::QueryAt(double factor) {
  const long key = std::lround(factor * 1e6);
  auto it = query_levels_.find(key);
  if (it != query_levels_.end()) return it->second;
  const auto t0 = Clock::now();
  QueryLevel ql;
  ql.factor = factor;
  cv::Mat small = ResizeArea(query_bgr_, factor);
  ql.mask = query_mask_.empty() ? cv::Mat() : ResizeArea(query_mask_, factor, cv::INTER_NEAREST);
  if (!ql.mask.empty()) {
    cv::threshold(ql.mask, ql.mask, 254, 255, cv::THRESH_BINARY);
    ql.mask = ErodeMask(ql.mask, 3);
  }
  ql.grey = NormalizeForMatching(small, ql.mask, o_.clahe_clip_limit, o_.clahe_tile_px);
  ql.features = DetectFeatures(ql.grey, ql.mask, o_.features);
  timings_["query_features"] += Seconds(t0);
  return query_levels_.emplace(key, std::move(ql)).first->second;
}

const cv::Mat& Registrar::LitMask() {
  if (!lit_mask_) lit_mask_ = WithoutDarkest(query_grey_, query_mask_, o_.fields_dark_fraction);
  return *lit_mask_;
}

std::vector<double> Registrar::ScaleHypotheses() const {
  if (hints_.scale) return {*hints_.scale};
  if (hints_.satellite_from_query_prior) return {hints_.satellite_from_query_prior->scale};
  std::vector<double> s;
  for (int k = static_cast<int>(std::floor(std::log2(o_.min_scale) + 1e-9));
       k <= static_cast<int>(std::ceil(std::log2(o_.max_scale) - 1e-9)); ++k) {
    s.push_back(std::pow(2.0, k));
  }
  // Most likely first: a render or photo is usually finer than the satellite.
  std::stable_sort(s.begin(), s.end(), [](double a, double b) {
    auto rank = [](double v) { return std::abs(std::log2(v) + 0.75); };
    return rank(a) < rank(b);
  });
  return s;
}

std::vector<double> Registrar::SectorCentres() const {
  if (hints_.rotation_deg) return {WrapDegrees360(*hints_.rotation_deg)};
  std::vector<double> c;
  const int n = std::max(1, o_.rotation_steps);
  for (int k = 0; k < n; ++k) c.push_back(360.0 * k / n);
  return c;
}

double Registrar::SectorHalfWidth() const {
  if (hints_.rotation_deg) return hints_.rotation_tolerance_deg + 25.0;
  if (o_.rotation_steps <= 1) return 181.0;
  return 180.0 / o_.rotation_steps + o_.rotation_sector_margin_deg;
}

bool Registrar::PlausibleScale(double s) const {
  if (hints_.scale) {
    return s >= *hints_.scale / (1 + hints_.scale_tolerance) / 1.05 &&
           s <= *hints_.scale * (1 + hints_.scale_tolerance) * 1.05;
  }
  return s >= o_.min_scale / 1.5 && s <= o_.max_scale * 1.5;
}

bool Registrar::InsidePrior(const Sim2& m, double slack_px) const {
  if (!hints_.prior_center_px) return true;
  return (m * query_center_ - *hints_.prior_center_px).norm() <=
         hints_.prior_radius_px * 1.1 + slack_px;
}

void Registrar::Search(RegistrationReport* report) {
  const double max_dim = std::max(query_bgr_.cols, query_bgr_.rows);
  const double w = std::min(1.0, o_.search_query_px / max_dim);
  const std::vector<double> scales = ScaleHypotheses();
  const std::vector<double> sectors = SectorCentres();
  const double half_width = SectorHalfWidth();
  const double sign = AngleSign(o_.features.type);
  int done = 0;
  for (double s : scales) {
    ReportProgress(progress_, "register", done++, static_cast<int64_t>(scales.size()),
                   "scale " + std::to_string(s));
    int level = static_cast<int>(std::lround(std::log2(std::max(1e-9, s / w))));
    {
      double area = static_cast<double>(sat_.Width()) * sat_.Height();
      if (hints_.prior_center_px) {
        const double side = 2 * (hints_.prior_radius_px + s * 0.625 * std::hypot(query_bgr_.cols, query_bgr_.rows));
        area = std::min(area, side * side);
      }
      int min_level = 0;
      while (area / std::pow(4.0, min_level) > o_.search_max_megapixels * 1e6) ++min_level;
      level = std::max(level, min_level);
      // A small footprint may go one level finer than the budget allows (4x
      // the pixels), so that the query keeps enough satellite pixels.
      if (min_level > 0 && level == min_level &&
          s * max_dim / std::pow(2.0, level) < o_.min_search_footprint_px) {
        level = min_level - 1;
      }
    }
    level = std::clamp(level, 0, index_.MaxLevel());
    if (!hints_.scale && !hints_.satellite_from_query_prior &&
        s * std::min(query_bgr_.cols, query_bgr_.rows) >
            o_.max_footprint_over_raster * std::max(sat_.Width(), sat_.Height())) {
      continue;  // the query would cover far more than the whole raster
    }
    const double f = std::pow(2.0, level);
    double qf = std::min(1.0, s / f);
    if (qf * max_dim < 48) continue;  // the query would cover too few satellite pixels
    // The satellite region: all of it, or the prior window plus the footprint.
    cv::Rect region;
    if (hints_.prior_center_px) {
      const double reach = hints_.prior_radius_px + s * 1.25 * 0.5 * std::hypot(query_bgr_.cols, query_bgr_.rows) + 32;
      const Eigen::Vector2d c = *hints_.prior_center_px;
      region = cv::Rect(cv::Point(static_cast<int>(std::floor(c.x() - reach)),
                                  static_cast<int>(std::floor(c.y() - reach))),
                        cv::Point(static_cast<int>(std::ceil(c.x() + reach)),
                                  static_cast<int>(std::ceil(c.y() + reach)))) &
               cv::Rect(0, 0, sat_.Width(), sat_.Height());
      if (region.empty()) continue;
    }
    const auto t0 = Clock::now();
    const SatelliteIndex::Level& sl = index_.Get(level, region);
    timings_["satellite_features"] += Seconds(t0);
    const QueryLevel& ql = QueryAt(qf);
    if (ql.features.size() < 8 || sl.features.size() < 8) continue;
    const auto t1 = Clock::now();
    MatchOptions mo = o_.matching;
    mo.knn = o_.search_knn;
    const std::vector<Match> matches = MatchFeatures(ql.features, sl.features, sl.index, mo);
    timings_["match"] += Seconds(t1);
    // level pixels <- query working pixels; full <- ...
    const Sim2 full_from_level = FullFromLevel(f, Eigen::Vector2d::Zero());
    const Sim2 work_from_query = ResizedFromFull(qf);
    const auto t2 = Clock::now();
    int best_here = 0;
    // Every match votes (generalised Hough, as Lowe's object recognition) for
    // the landing point of the query centre, from its own keypoint rotation
    // and scale; per rotation sector the strongest vote peaks are fitted.
    const double cell = std::max(12.0, 0.1 * qf * max_dim);
    const Eigen::Vector2d qc_work = work_from_query * query_center_;
    struct Vote {
      Eigen::Vector2d src, dst, centre;
      double angle_deg;  // pixel-frame angle (CCW on screen = minus this)
    };
    std::vector<Vote> votes;
    votes.reserve(matches.size());
    const double max_log_scale = hints_.scale ? 0.7 : 1.0;  // octaves
    for (const Match& m : matches) {
      const cv::KeyPoint& a = ql.features.keypoints[m.query];
      const cv::KeyPoint& b = sl.features.keypoints[m.satellite];
      const double rot_ccw = WrapDegrees360((b.angle - a.angle) / sign);
      const double sigma = b.size / std::max(1e-3f, a.size);
      if (std::abs(std::log2(sigma)) > max_log_scale) continue;
      Vote v;
      v.src = Eigen::Vector2d(a.pt.x, a.pt.y);
      v.dst = Eigen::Vector2d(b.pt.x, b.pt.y);
      v.angle_deg = -rot_ccw;
      const Sim2 local(1.0, RadFromDeg(v.angle_deg), Eigen::Vector2d::Zero());
      v.centre = v.dst + local * (qc_work - v.src);
      votes.push_back(v);
    }
    for (double centre : sectors) {
      RegistrationHypothesis h;
      h.stage = "search";
      h.scale_hypothesis = s;
      h.sector_deg = centre;
      std::vector<int> in_sector;
      for (int k = 0; k < static_cast<int>(votes.size()); ++k) {
        if (std::abs(WrapDegrees180(-votes[k].angle_deg - centre)) <= half_width) in_sector.push_back(k);
      }
      h.num_matches = static_cast<int>(in_sector.size());
      // Vote grid (centre cell x 30-degree angle bin).
      std::map<std::tuple<int, int, int>, std::vector<int>> grid;
      for (int k : in_sector) {
        const Vote& v = votes[k];
        const int cx = static_cast<int>(std::floor(v.centre.x() / cell));
        const int cy = static_cast<int>(std::floor(v.centre.y() / cell));
        const int ab = static_cast<int>(std::floor(WrapDegrees360(v.angle_deg) / 30.0));
        grid[{cx, cy, ab}].push_back(k);
      }
      // Peaks: sum over the 3x3x3 neighbourhood.
      std::vector<std::pair<int, std::tuple<int, int, int>>> peaks;
      for (const auto& [key, ids] : grid) {
        int n = 0;
        for (int dx = -1; dx <= 1; ++dx)
          for (int dy = -1; dy <= 1; ++dy)
            for (int da = -1; da <= 1; ++da) {
              auto it = grid.find({std::get<0>(key) + dx, std::get<1>(key) + dy,
                                   (std::get<2>(key) + da + 12) % 12});
              if (it != grid.end()) n += static_cast<int>(it->second.size());
            }
        if (n >= 4) peaks.push_back({n, key});
      }
      std::sort(peaks.begin(), peaks.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
      struct Fitted {
        Sim2 model;
        int inliers;
        double rms;
      };
      std::vector<Fitted> fitted;
      std::vector<Eigen::Vector2d> all_src, all_dst;
      for (int k : in_sector) {
        all_src.push_back(votes[k].src);
        all_dst.push_back(votes[k].dst);
      }
      for (size_t p = 0; p < peaks.size() && p < 6; ++p) {
        const auto key = peaks[p].second;
        std::vector<Eigen::Vector2d> src, dst;
        for (int dx = -1; dx <= 1; ++dx)
          for (int dy = -1; dy <= 1; ++dy)
            for (int da = -1; da <= 1; ++da) {
              auto it = grid.find({std::get<0>(key) + dx, std::get<1>(key) + dy,
                                   (std::get<2>(key) + da + 12) % 12});
              if (it == grid.end()) continue;
              for (int k : it->second) {
                src.push_back(votes[k].src);
                dst.push_back(votes[k].dst);
              }
            }
        if (src.size() < 4) continue;
        SimilarityFit fit = FitSimilarityRansac(src, dst, o_.ransac_threshold_px,
                                                std::min(o_.ransac_max_trials, 2000), o_.seed + p);
        if (!fit.success) continue;
        // Inliers among all of the sector's matches; one more refit.
        SimilarityFit full = fit;
        {
          std::vector<Eigen::Vector2d> in_s, in_d;
          for (size_t k = 0; k < all_src.size(); ++k) {
            if ((fit.target_from_source * all_src[k] - all_dst[k]).norm() <= o_.ransac_threshold_px) {
              in_s.push_back(all_src[k]);
              in_d.push_back(all_dst[k]);
            }
          }
          auto refit = EstimateSim2Umeyama(in_s, in_d, true);
          if (refit) full.target_from_source = *refit;
          int n = 0;
          double ss = 0;
          for (size_t k = 0; k < all_src.size(); ++k) {
            const double e = (full.target_from_source * all_src[k] - all_dst[k]).norm();
            if (e <= o_.ransac_threshold_px) {
              ++n;
              ss += e * e;
            }
          }
          full.num_inliers = n;
          full.rms_px = n ? std::sqrt(ss / n) : 0;
        }
        const Sim2 model = full_from_level * full.target_from_source * work_from_query;
        const double rot_off = std::abs(WrapDegrees180(RotationDegOf(model) - centre));
        if (!PlausibleScale(model.scale) || rot_off > half_width || !InsidePrior(model, 3 * f)) continue;
        if (!hints_.scale && std::abs(std::log2(model.scale / s)) > o_.max_scale_octaves_from_level) continue;
        bool dup = false;
        for (Fitted& g : fitted) {
          if (SameAnswer(g.model, model, query_center_, std::max(3 * f, 0.1 * model.scale * max_dim))) {
            dup = true;
            if (full.num_inliers > g.inliers) g = {model, full.num_inliers, full.rms_px};
          }
        }
        if (!dup) fitted.push_back({model, full.num_inliers, full.rms_px});
      }
      std::sort(fitted.begin(), fitted.end(), [](const Fitted& a, const Fitted& b) { return a.inliers > b.inliers; });
      for (size_t k = 0; k < fitted.size() && k < 2; ++k) {
        RegistrationHypothesis hk = h;
        hk.stage = k == 0 ? "search" : "second-place";
        hk.satellite_from_query = fitted[k].model;
        hk.rotation_deg = RotationDegOf(fitted[k].model);
        hk.scale = fitted[k].model.scale;
        hk.num_inliers = fitted[k].inliers;
        candidates_.push_back({fitted[k].model, fitted[k].inliers, fitted[k].rms, f,
                               static_cast<int>(report->hypotheses.size())});
        best_here = std::max(best_here, fitted[k].inliers);
        report->hypotheses.push_back(hk);
      }
      if (fitted.empty()) report->hypotheses.push_back(h);
    }
    timings_["ransac"] += Seconds(t2);
    if (best_here >= o_.early_exit_min_inliers &&
        best_here >= o_.early_exit_inlier_ratio * std::max<size_t>(1, ql.features.size())) {
      break;  // clearly good
    }
  }
}

FineResult Registrar::Verify(const Sim2& satellite_from_query, double radius_sat_px,
                             double angular_tolerance_rad) {
  FineResult r;
  const auto t0 = Clock::now();
  const double s = satellite_from_query.scale;
  const int qw = query_bgr_.cols, qh = query_bgr_.rows;
  const cv::Rect2d fp = FootprintBounds(satellite_from_query, qw, qh);
  const double x0 = fp.x, y0 = fp.y, x1 = fp.x + fp.width, y1 = fp.y + fp.height;
  const double margin = 0.08 * std::max(x1 - x0, y1 - y0) + radius_sat_px + 8;
  const cv::Rect crop_full =
      cv::Rect(cv::Point(static_cast<int>(std::floor(x0 - margin)), static_cast<int>(std::floor(y0 - margin))),
               cv::Point(static_cast<int>(std::ceil(x1 + margin)), static_cast<int>(std::ceil(y1 + margin)))) &
      cv::Rect(0, 0, sat_.Width(), sat_.Height());
  if (crop_full.width < 16 || crop_full.height < 16) return r;
  // Crop pixels per satellite pixel: the query's detail where it is coarser;
  // a small footprint is upsampled (up to 4x) so that both sides yield enough
  // keypoints; at most fine_max_px on the longer side.
  const double footprint = std::max(x1 - x0, y1 - y0);
  double f = std::max({s, std::min(1.0, footprint / 400.0), 0.25,
                       std::max(crop_full.width, crop_full.height) / double(o_.fine_max_px)});
  cv::Mat crop, crop_mask;
  if (f >= 1.0) {
    const int out_w = std::max(1, static_cast<int>(std::lround(crop_full.width / f)));
    const int out_h = std::max(1, static_cast<int>(std::lround(crop_full.height / f)));
    f = crop_full.width / double(out_w);  // exact for x; y within a fraction of a pixel
    const RasterWindow win =
        sat_.Read(crop_full.x, crop_full.y, crop_full.width, crop_full.height, out_w, out_h);
    crop = MatFromImageU8(win.image);
    crop_mask = win.mask.empty() ? cv::Mat() : MatFromImageU8(win.mask);
  } else {
    const RasterWindow win = sat_.Read(crop_full.x, crop_full.y, crop_full.width,
                                       crop_full.height, crop_full.width, crop_full.height);
    crop = ResizeArea(MatFromImageU8(win.image), 1.0 / f, cv::INTER_CUBIC);
    if (!win.mask.empty()) crop_mask = ResizeArea(MatFromImageU8(win.mask), 1.0 / f, cv::INTER_NEAREST);
  }
  if (crop.empty()) return r;
  const Sim2 full_from_crop = FullFromLevel(f, Eigen::Vector2d(crop_full.x, crop_full.y));
  const Sim2 crop_from_full = full_from_crop.Inverse();
  Sim2 crop_from_query = crop_from_full * satellite_from_query;
  // Pre-shrink the query so the warp does not alias.
  const double g = std::min(1.0, crop_from_query.scale * 1.0);
  const QueryLevel* qlp = nullptr;
  cv::Mat qsmall_bgr = g < 0.95 ? ResizeArea(query_bgr_, g) : query_bgr_;
  cv::Mat qsmall_mask;
  if (!query_mask_.empty()) {
    qsmall_mask = g < 0.95 ? ResizeArea(query_mask_, g, cv::INTER_NEAREST) : query_mask_;
  }
  (void)qlp;
  const Sim2 qsmall_from_query = g < 0.95 ? ResizedFromFull(g) : Sim2();
  const Sim2 query_from_qsmall = qsmall_from_query.Inverse();

  cv::Mat sat_grey = NormalizeForMatching(crop, crop_mask, o_.clahe_clip_limit, o_.clahe_tile_px);
  cv::Mat sat_valid = crop_mask.empty() ? cv::Mat(crop.size(), CV_8U, cv::Scalar(255)) : crop_mask.clone();
  FeatureOptions fo = o_.features;
  const FeatureSet sat_features = DetectFeatures(sat_grey, ErodeMask(sat_valid, 2), fo);

  auto warp_query = [&](const Sim2& c_from_q, cv::Mat* grey, cv::Mat* mask) {
    const Sim2 c_from_small = c_from_q * query_from_qsmall;
    cv::Mat M = ToCvMatAffine(c_from_small);
    cv::Mat warped, wmask;
    cv::warpAffine(qsmall_bgr, warped, M, crop.size(), cv::INTER_LINEAR, cv::BORDER_CONSTANT);
    cv::Mat src_mask = qsmall_mask.empty() ? cv::Mat(qsmall_bgr.size(), CV_8U, cv::Scalar(255)) : qsmall_mask;
    cv::warpAffine(src_mask, wmask, M, crop.size(), cv::INTER_NEAREST, cv::BORDER_CONSTANT, cv::Scalar(0));
    wmask = ErodeMask(wmask, 2);
    cv::bitwise_and(wmask, sat_valid, wmask);
    *mask = wmask;
    *grey = NormalizeForMatching(warped, wmask, o_.clahe_clip_limit, o_.clahe_tile_px);
  };
  cv::Mat wq_grey, wq_mask;
  warp_query(crop_from_query, &wq_grey, &wq_mask);
  if (cv::countNonZero(wq_mask) < 400) return r;
  const FeatureSet wq_features = DetectFeatures(wq_grey, wq_mask, fo);
  timings_["verify_features"] += Seconds(t0);
  if (wq_features.size() < 6 || sat_features.size() < 6) return r;

  // Guided matching, then fitting; twice, the window shrinking.
  const auto t1 = Clock::now();
  const Eigen::Vector2d centre_crop = crop_from_query * query_center_;
  Sim2 correction;  // crop <- warped query
  SimilarityFit fit;
  std::vector<Match> matches;
  std::vector<Eigen::Vector2d> src, dst;
  const double r0 = radius_sat_px / f;
  // The in-window second place (another place inside the window), if any:
  // its correction (crop <- warped query) and inliers.
  std::optional<Sim2> second_correction;
  int second_inliers = 0;
  const Sim2 crop_from_query_initial = crop_from_query;  // the warp of wq_features
  for (int pass = 0; pass < 3; ++pass) {
    std::vector<Eigen::Vector2d> predicted(wq_features.size());
    std::vector<double> radius(wq_features.size());
    for (size_t i = 0; i < wq_features.size(); ++i) {
      const Eigen::Vector2d p(wq_features.keypoints[i].pt.x, wq_features.keypoints[i].pt.y);
      predicted[i] = correction * p;
      if (pass == 0) {
        radius[i] = r0 + angular_tolerance_rad * (p - centre_crop).norm();
      } else {
        radius[i] = std::max(3.0, 2.5 * o_.fine_threshold_px);
      }
    }
    matches = GuidedMatch(wq_features, predicted, radius, sat_features, o_.matching);
    src.clear();
    dst.clear();
    for (const Match& m : matches) {
      src.emplace_back(wq_features.keypoints[m.query].pt.x, wq_features.keypoints[m.query].pt.y);
      dst.emplace_back(sat_features.keypoints[m.satellite].pt.x, sat_features.keypoints[m.satellite].pt.y);
    }
    if (src.size() < 6) return r;
    SimilarityFit trial = FitSimilarityRansac(src, dst, o_.fine_threshold_px * (pass == 0 ? 1.5 : 1.0),
                                              o_.ransac_max_trials, o_.seed + 7 + pass);
    if (!trial.success) return r;
    if (o_.ceres_refine) RefineSimilarityCeres(src, dst, o_.huber_px, o_.fine_threshold_px, &trial);
    fit = trial;
    // Second place among the guided matches (another place inside the window).
    if (pass == 0) {
      std::vector<Eigen::Vector2d> s2, d2;
      for (size_t k = 0; k < src.size(); ++k) {
        if (fit.inlier_mask[k]) continue;
        s2.push_back(src[k]);
        d2.push_back(dst[k]);
      }
      if (s2.size() >= 6) {
        SimilarityFit f2 = FitSimilarityRansac(s2, d2, o_.fine_threshold_px,
                                               o_.ransac_max_trials, o_.seed + 99);
        if (f2.success) {
          const Eigen::Vector2d c = centre_crop;
          // Another place inside the window (not a sliver of the same one).
          if ((f2.target_from_source * c - fit.target_from_source * c).norm() >
              std::max(4 * o_.fine_threshold_px, 0.5 * r0)) {
            second_correction = f2.target_from_source;
            second_inliers = f2.num_inliers;
          }
        }
      }
    }
    correction = fit.target_from_source;
  }
  timings_["verify_match_fit"] += Seconds(t1);
  crop_from_query = correction * crop_from_query;
  r.rms_crop_px = fit.rms_px;

  // Dense agreement of a warp (crop <- query) with the crop, at most ~800 px.
  const double kd = std::min(1.0, 800.0 / std::max(crop.cols, crop.rows));
  const cv::Mat sat_small = kd < 1 ? ResizeArea(sat_grey, kd) : sat_grey;
  auto dense_of = [&](const Sim2& c_from_q) {
    cv::Mat g, m;
    warp_query(c_from_q, &g, &m);
    if (kd < 1) {
      g = ResizeArea(g, kd);
      m = ResizeArea(m, kd, cv::INTER_NEAREST);
    }
    return GradientAgreement(g, sat_small, m, 1.0);
  };

  {
    const auto t3 = Clock::now();
    r.dense_score = dense_of(crop_from_query);
    if (second_correction) {
      // The second place's warp: its correction applied to the initial warp.
      const double d2 = dense_of(*second_correction * crop_from_query_initial);
      r.second_place_ratio = HypothesisScore(second_inliers, d2, o_.dense_floor) /
                             std::max(1e-9, HypothesisScore(fit.num_inliers, r.dense_score, o_.dense_floor));
    }
    timings_["dense_score"] += Seconds(t3);
  }
  r.satellite_from_query = full_from_crop * crop_from_query;
  r.num_matches = static_cast<int>(matches.size());
  r.num_inliers = fit.num_inliers;
  r.crop_factor = f;
  r.rms_sat_px = fit.rms_px * f;
  // Correspondences in full-resolution frames.
  const Sim2 query_from_crop_wq = crop_from_query_initial.Inverse();  // query <- warped-query crop
  for (size_t k = 0; k < src.size(); ++k) {
    if (!fit.inlier_mask[k]) continue;
    r.inliers.push_back({query_from_crop_wq * src[k], full_from_crop * dst[k]});
  }
  r.success = true;
  return r;
}

RegistrationReport Registrar::Run() {
  const auto t_start = Clock::now();
  RegistrationReport report;
  report.query_center_px = query_center_;
  const bool full_prior = hints_.satellite_from_query_prior.has_value() ||
                          (hints_.prior_center_px && hints_.rotation_deg && hints_.scale);
  FineResult best;
  int best_hyp = -1;
  double second_ratio = 0;
  if (full_prior) {
    report.mode = "prior";
    Sim2 prior;
    if (hints_.satellite_from_query_prior) {
      prior = *hints_.satellite_from_query_prior;
    } else {
      // satellite_from_query: rotation angle (pixel frame) = -rotation_deg.
      prior = Sim2(*hints_.scale, RadFromDeg(-*hints_.rotation_deg), Eigen::Vector2d::Zero());
      prior.translation = *hints_.prior_center_px - prior * query_center_;
    }
    const double radius = hints_.prior_radius_px > 0 ? hints_.prior_radius_px : o_.default_prior_radius_px;
    const double ang = RadFromDeg(hints_.rotation_tolerance_deg) + hints_.scale_tolerance;
    best = Verify(prior, radius, ang);
    RegistrationHypothesis h;
    h.stage = "prior";
    h.scale_hypothesis = prior.scale;
    h.sector_deg = RotationDegOf(prior);
    h.satellite_from_query = best.success ? best.satellite_from_query : prior;
    h.rotation_deg = RotationDegOf(h.satellite_from_query);
    h.scale = h.satellite_from_query.scale;
    h.num_matches = best.num_matches;
    h.num_inliers = best.num_inliers;
    h.verified = true;
    h.verified_inliers = best.num_inliers;
    h.dense_score = best.dense_score;
    report.hypotheses.push_back(h);
    best_hyp = 0;
    second_ratio = best.second_place_ratio;
  } else {
    report.mode = "search";
    Search(&report);
    std::sort(candidates_.begin(), candidates_.end(),
              [](const Candidate& a, const Candidate& b) { return a.inliers > b.inliers; });
    // Distinct candidates, best first.
    std::vector<Candidate> distinct;
    for (const Candidate& c : candidates_) {
      bool dup = false;
      for (const Candidate& d : distinct) {
        const double tol = std::max(8.0, 0.1 * d.model.scale * std::hypot(query_bgr_.cols, query_bgr_.rows));
        if (SameAnswer(c.model, d.model, query_center_, tol)) dup = true;
      }
      if (!dup) distinct.push_back(c);
    }
    ReportProgress(progress_, "register", 1, 2, "verifying");
    const double best_coarse = distinct.empty() ? 0 : distinct[0].inliers;
    // Verify the strongest distinct candidates at full detail, then rank the
    // verified ones by score (inliers x dense agreement).
    std::vector<std::pair<FineResult, int>> verified;  // result, hypothesis index
    for (size_t k = 0; k < distinct.size() && static_cast<int>(k) < o_.max_verified; ++k) {
      const Candidate& c = distinct[k];
      if (k > 0 && (c.inliers < o_.verify_runner_up_ratio * best_coarse || c.inliers < 4)) break;
      const double radius = std::clamp(3.0 * c.rms_level_px * c.level_factor + 3 * c.level_factor,
                                       6.0, 40.0 * c.level_factor);
      FineResult fr = Verify(c.model, radius, RadFromDeg(0.5));
      RegistrationHypothesis& h = report.hypotheses[c.hypothesis];
      h.verified = true;
      h.verified_inliers = fr.success ? fr.num_inliers : 0;
      h.dense_score = fr.success ? fr.dense_score : 0;
      const bool clear = k == 0 && fr.success && fr.num_inliers >= o_.clear_verified_inliers &&
                         fr.dense_score >= 2 * o_.min_dense_score &&
                         fr.second_place_ratio < 1.0 - o_.max_second_ratio;
      if (fr.success) verified.emplace_back(std::move(fr), c.hypothesis);
      // Clearly good, and no runner-up close enough to compete: stop.
      if (clear && (distinct.size() < 2 || distinct[1].inliers < o_.clear_runner_up_ratio * best_coarse)) break;
    }
    auto score = [&](const FineResult& f) {
      return HypothesisScore(f.num_inliers, f.dense_score, o_.dense_floor);
    };
    std::sort(verified.begin(), verified.end(),
              [&](const auto& x, const auto& y) { return score(x.first) > score(y.first); });
    if (!verified.empty()) {
      best = verified[0].first;
      best_hyp = verified[0].second;
      const double best_score = std::max(1e-9, score(best));
      second_ratio = best.second_place_ratio;
      for (size_t k = 1; k < verified.size(); ++k) {
        const FineResult& fr = verified[k].first;
        // Two candidates that converge to the same answer are not competitors.
        if (SameAnswer(fr.satellite_from_query, best.satellite_from_query, query_center_,
                       std::max(8.0, 0.05 * fr.satellite_from_query.scale *
                                         std::hypot(query_bgr_.cols, query_bgr_.rows)))) {
          continue;
        }
        second_ratio = std::max(second_ratio, score(fr) / best_score);
      }
    }
  }
  if (!best.success) {
    report.status = "rejected";
    report.reason = report.hypotheses.empty() ? "no features to match"
                                              : "no hypothesis survived verification at full detail";
  } else {
    report.method = "features";
    report.satellite_from_query = best.satellite_from_query;
    report.scale = best.satellite_from_query.scale;
    report.rotation_deg = RotationDegOf(best.satellite_from_query);
    report.num_matches = best.num_matches;
    report.num_inliers = best.num_inliers;
    report.inlier_ratio = best.num_matches ? best.num_inliers / double(best.num_matches) : 0;
    report.residual_px = best.rms_sat_px;
    report.second_best_ratio = second_ratio;
    report.dense_score = best.dense_score;
    std::vector<Eigen::Vector2d> qpts;
    for (const auto& c : best.inliers) qpts.push_back(c.query);
    report.coverage = valid_area_ > 0 ? std::min(1.0, ConvexHullArea(qpts) / valid_area_) : 0;
    report.inliers = best.inliers;
    report.center_px = best.satellite_from_query * query_center_;
    // The residual is judged at the crop's level (in satellite pixels it grows
    // with the crop factor).
    report.confidence_terms["residual_level_px"] = best.rms_crop_px;
    ApplyConfidenceGate(o_, hints_, &report);
    if (report.ok() && o_.dense_refine) {
      const auto t0 = Clock::now();
      // The coarse pass's wider basin corrects a feature fit off in scale or rotation.
      const DenseRefinement p =
          RefineDenseCoarseToFine(query_grey_, LitMask(), sat_, report.satellite_from_query, FieldAlignOptions());
      double shift = 0;
      if (p.success) {
        shift = LargestMove(report.satellite_from_query, p.satellite_from_query, query_bgr_.cols, query_bgr_.rows);
        report.confidence_terms["dense_polish_shift_px"] = shift;
      }
      const double max_shift = MaxFitShift(report.scale);
      if (p.success && p.significance >= o_.min_dense_significance && shift > max_shift) {
        // Two independent fits of one place disagree (shadows of another sun,
        // a biased set of feature matches): which is right is not known.
        std::ostringstream why;
        why.precision(3);
        why << "the feature fit and the orientation-field fit disagree by " << shift
            << " satellite px (> " << max_shift << ")";
        report.status = "rejected";
        report.reason = why.str();
        report.confidence_terms["polish_agreement"] = 0.5 * max_shift / shift;
        report.confidence = std::min(report.confidence, 0.5 * max_shift / shift);
      } else if (p.success && p.significance >= o_.min_dense_significance &&
                 PlausibleScale(p.satellite_from_query.scale)) {
        report.satellite_from_query = p.satellite_from_query;
        report.scale = p.satellite_from_query.scale;
        report.rotation_deg = RotationDegOf(p.satellite_from_query);
        report.center_px = p.satellite_from_query * query_center_;
        report.field_agreement = p.agreement;
        report.dense_refined = true;
      }
      report.confidence_terms["dense_polish_significance"] = p.significance;
      timings_["dense_polish"] += Seconds(t0);
    }
  }
  (void)best_hyp;
  // When the field alignment disagrees with a strong feature fit, the fields
  // are not asked again (they would find their own pose: a shadow moved by
  // another sun); a weak feature fit (a few matches across sources, often
  // biased) is left to the dense stage.
  const bool strong_disagreement = report.confidence_terms.count("polish_agreement") &&
                                   best.num_inliers >= o_.trusted_feature_inliers;
  if (!report.ok() && o_.dense_search && !strong_disagreement) DenseStage(&report);
  report.timings_s = timings_;
  report.time_s = Seconds(t_start);
  report.timings_s["total"] = report.time_s;
  return report;
}

void Registrar::DenseStage(RegistrationReport* report) {
  const auto t0 = Clock::now();
  const int qw = query_bgr_.cols, qh = query_bgr_.rows;
  const std::optional<Sim2>& prior = hints_.satellite_from_query_prior;
  // Scales, rotations and region, as narrowed by the hints.
  double lo = o_.min_scale, hi = o_.max_scale;
  if (hints_.scale) {
    lo = *hints_.scale / (1 + hints_.scale_tolerance);
    hi = *hints_.scale * (1 + hints_.scale_tolerance);
  } else if (prior) {
    lo = prior->scale / 1.25;
    hi = prior->scale * 1.25;
  }
  std::vector<double> scales;
  for (double v = lo; v <= hi * 1.0001; v *= o_.dense.scale_step) {
    if (!hints_.scale && !prior &&
        v * std::min(qw, qh) > o_.max_footprint_over_raster * std::max(sat_.Width(), sat_.Height())) {
      continue;
    }
    scales.push_back(v);
  }
  std::optional<double> heading = hints_.rotation_deg;
  double heading_tol = hints_.rotation_tolerance_deg;
  if (!heading && prior) {
    heading = RotationDegOf(*prior);
    heading_tol = std::max(heading_tol, 10.0);
  }
  std::vector<double> rotations;
  const double step = o_.dense.rotation_step_deg;
  if (heading) {
    const double half = heading_tol + 0.5 * step;
    const int n = static_cast<int>(std::ceil(2 * half / step));
    for (int k = 0; k <= n; ++k) rotations.push_back(WrapDegrees360(*heading - half + 2 * half * k / n));
  } else {
    for (double d = 0; d < 360 - 1e-9; d += step) rotations.push_back(d);
  }
  cv::Rect region;  // empty: the whole raster
  std::optional<Eigen::Vector2d> centre = hints_.prior_center_px;
  double radius = hints_.prior_radius_px;
  if (!centre && prior) {
    centre = *prior * query_center_;
    radius = hints_.prior_radius_px > 0 ? hints_.prior_radius_px : o_.default_prior_radius_px;
  }
  if (centre) {
    const double reach = radius + hi * 0.625 * std::hypot(qw, qh) + 32;
    region = cv::Rect(cv::Point(static_cast<int>(std::floor(centre->x() - reach)),
                                static_cast<int>(std::floor(centre->y() - reach))),
                      cv::Point(static_cast<int>(std::ceil(centre->x() + reach)),
                                static_cast<int>(std::ceil(centre->y() + reach)))) &
             cv::Rect(0, 0, sat_.Width(), sat_.Height());
    if (region.empty()) return;
  }
  ReportProgress(progress_, "register", 1, 2, "dense search");
  const std::vector<DenseCandidate> candidates =
      DenseSearch(query_grey_, query_mask_, sat_, region, scales, rotations, o_.dense, &index_.dense());
  timings_["dense_search"] += Seconds(t0);

  // Refinement of each candidate, coarse then fine.
  const auto t1 = Clock::now();
  struct Refined {
    DenseRefinement r;
    double search_score;
  };
  std::vector<Refined> refined;
  const FieldAlignOptions fa;
  for (const DenseCandidate& c : candidates) {
    const DenseRefinement r = RefineDenseCoarseToFine(query_grey_, query_mask_, sat_, c.satellite_from_query, fa);
    RegistrationHypothesis h;
    h.stage = "dense";
    h.scale_hypothesis = c.scale;
    h.sector_deg = c.rotation_deg;
    h.satellite_from_query = r.success ? r.satellite_from_query : c.satellite_from_query;
    h.rotation_deg = RotationDegOf(h.satellite_from_query);
    h.scale = h.satellite_from_query.scale;
    h.num_matches = r.num_samples;
    h.num_inliers = r.num_agreeing;
    h.verified = r.success;
    h.verified_inliers = r.num_agreeing;
    h.dense_score = r.agreement;
    h.significance = r.significance;
    report->hypotheses.push_back(h);
    if (!r.success || !PlausibleScale(r.satellite_from_query.scale) ||
        !InsidePrior(r.satellite_from_query, 3 * r.level_factor)) {
      continue;
    }
    refined.push_back({r, c.score});
  }
  timings_["dense_refine"] += Seconds(t1);
  const std::string feature_reason = report->reason;
  if (refined.empty()) {
    report->reason = feature_reason + "; dense stage: no pose survived refinement";
    return;
  }
  std::stable_sort(refined.begin(), refined.end(),
                   [](const Refined& a, const Refined& b) { return a.r.significance > b.r.significance; });
  DenseRefinement best = refined[0].r;
  // The fields' fit again without the query's darkest share: when its own
  // shadows, cast elsewhere by the satellite's sun, carried the fit, the two
  // disagree (cross-source pairs lose too much without their dark areas
  // (water, dark fields) to be searched that way from the start). Then the
  // whole query's fit is restarted from there: a more significant optimum
  // found there replaces the one the shadows held; otherwise the answer is
  // refused.
  const double max_shift = MaxFitShift(best.satellite_from_query.scale);
  double shadow_move = 0, lit_shift = 0, restart_significance = 0;
  if (o_.fields_dark_fraction > 0) {
    const DenseRefinement lit = RefineDenseCoarseToFine(query_grey_, LitMask(), sat_, best.satellite_from_query, fa);
    if (lit.success && lit.significance >= o_.min_dense_significance) {
      shadow_move = LargestMove(best.satellite_from_query, lit.satellite_from_query, qw, qh);
      lit_shift = shadow_move;
      if (shadow_move > max_shift) {
        const DenseRefinement again =
            RefineDenseCoarseToFine(query_grey_, query_mask_, sat_, lit.satellite_from_query, fa);
        if (again.success && again.significance > best.significance &&
            PlausibleScale(again.satellite_from_query.scale) &&
            InsidePrior(again.satellite_from_query, 3 * again.level_factor)) {
          restart_significance = again.significance;
          best = again;
          shadow_move = LargestMove(best.satellite_from_query, lit.satellite_from_query, qw, qh);
        }
        // Otherwise refused below: back where it was (the whole query's fit
        // may have no optimum where the truth is when shadows dominate it),
        // or a second, weaker optimum.
      }
    }
  }
  double second = 0;
  const double tol = std::max(8.0, 0.05 * best.satellite_from_query.scale * std::hypot(qw, qh));
  for (const Refined& other : refined) {
    if (SameAnswer(other.r.satellite_from_query, best.satellite_from_query, query_center_, tol)) continue;
    second = std::max(second, other.r.significance);
  }
  const double second_ratio = best.significance > 0 ? second / best.significance : 1.0;
  // The dense gate (same form as the feature gate: each term 0.5 at its threshold).
  auto above = [](double v, double t) { return v <= 0 ? 0.0 : v / (v + t); };
  std::map<std::string, double> terms;
  terms["significance"] = above(best.significance, o_.min_dense_significance);
  terms["margin"] = above(1.0 - second_ratio, 1.0 - o_.max_dense_second_ratio);
  report->confidence_terms.clear();
  if (restart_significance > 0) report->confidence_terms["dense_restart_from_lit"] = restart_significance;
  if (lit_shift > 0) report->confidence_terms["dense_lit_shift_px"] = lit_shift;
  report->confidence_terms["dense_second_ratio"] = second_ratio;
  report->confidence_terms["dense_agreement"] = best.agreement;
  report->confidence_terms["dense_significance"] = best.significance;
  report->confidence_terms["dense_search_score"] = refined[0].search_score;
  report->method = "dense";
  report->satellite_from_query = best.satellite_from_query;
  report->scale = best.satellite_from_query.scale;
  report->rotation_deg = RotationDegOf(best.satellite_from_query);
  report->num_matches = best.num_samples;
  report->num_inliers = best.num_agreeing;
  report->inlier_ratio = best.num_samples ? best.num_agreeing / double(best.num_samples) : 0;
  report->residual_px = 0;
  report->coverage = 0;
  report->inliers.clear();
  report->second_best_ratio = second_ratio;
  report->field_agreement = best.agreement;
  report->dense_score = best.agreement;
  report->dense_refined = true;
  report->center_px = best.satellite_from_query * query_center_;
  if (shadow_move > max_shift) terms["lit_agreement"] = 0.5 * max_shift / shadow_move;
  const std::string worst = GateVerdict(terms, o_.min_confidence, report);
  if (report->ok()) return;
  std::ostringstream why;
  why.precision(3);
  why << feature_reason << "; dense stage: ";
  if (worst == "margin") {
    why << "ambiguous: a distinct pose has " << second_ratio << " of the best's significance (> "
        << o_.max_dense_second_ratio << ")";
  } else if (worst == "lit_agreement") {
    why << "the fit without the query's darkest " << o_.fields_dark_fraction << " (its shadows) lies "
        << shadow_move << " satellite px away (> " << max_shift << ")";
  } else {
    why << "significance " << best.significance << " under " << o_.min_dense_significance
        << " (field agreement " << best.agreement << ")";
  }
  why << "; confidence " << report->confidence << " < " << o_.min_confidence;
  report->reason = why.str();
}

}  // namespace

bool RegisterOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& e) { return *error = e, false; };
  if (features.keypoints_per_megapixel <= 0 || features.max_keypoints < 10) {
    return fail("features: keypoints_per_megapixel must be > 0 and max_keypoints >= 10");
  }
  if (features.grid_cell_px < 8) return fail("features: grid_cell_px must be >= 8");
  if (matching.ratio > 1) return fail("matching: ratio must be <= 1");
  if (search_query_px < 64) return fail("search_query_px must be >= 64");
  if (!(min_scale > 0) || !(max_scale >= min_scale)) return fail("need 0 < min_scale <= max_scale");
  if (rotation_steps < 1 || rotation_steps > 72) return fail("rotation_steps must be in [1, 72]");
  if (!(ransac_threshold_px > 0) || !(fine_threshold_px > 0)) return fail("RANSAC thresholds must be > 0");
  if (ransac_max_trials < 10) return fail("ransac_max_trials must be >= 10");
  if (fine_max_px < 128) return fail("fine_max_px must be >= 128");
  if (!(huber_px > 0)) return fail("huber_px must be > 0");
  if (min_inliers < 3) return fail("min_inliers must be >= 3");
  if (min_inlier_ratio < 0 || min_inlier_ratio >= 1) return fail("min_inlier_ratio must be in [0, 1)");
  if (min_coverage < 0 || min_coverage >= 1) return fail("min_coverage must be in [0, 1)");
  if (!(max_second_ratio > 0 && max_second_ratio < 1)) return fail("max_second_ratio must be in (0, 1)");
  if (!(max_residual_px > 0)) return fail("max_residual_px must be > 0");
  if (!(min_dense_score >= 0 && min_dense_score < 1)) return fail("min_dense_score must be in [0, 1)");
  if (!(dense_floor > 0 && dense_floor <= 1)) return fail("dense_floor must be in (0, 1]");
  if (max_verified < 1) return fail("max_verified must be >= 1");
  if (clear_verified_inliers < min_inliers) return fail("clear_verified_inliers must be >= min_inliers");
  if (!(clear_runner_up_ratio >= 0 && clear_runner_up_ratio <= 1)) return fail("clear_runner_up_ratio must be in [0, 1]");
  if (!(verify_runner_up_ratio >= 0 && verify_runner_up_ratio <= 1)) {
    return fail("verify_runner_up_ratio must be in [0, 1]");
  }
  if (!(max_scale_octaves_from_level > 0)) return fail("max_scale_octaves_from_level must be > 0");
  if (!(max_footprint_over_raster > 0)) return fail("max_footprint_over_raster must be > 0");
  if (min_confidence < 0 || min_confidence > 1) return fail("min_confidence must be in [0, 1]");
  if (dense_search && !dense.IsValid(error)) return false;
  if (!(min_dense_significance > 0)) return fail("min_dense_significance must be > 0");
  if (!(max_polish_shift_px > 0)) return fail("max_polish_shift_px must be > 0");
  if (!(fields_dark_fraction >= 0 && fields_dark_fraction < 0.9)) {
    return fail("fields_dark_fraction must be in [0, 0.9)");
  }
  if (trusted_feature_inliers < min_inliers) return fail("trusted_feature_inliers must be >= min_inliers");
  if (!(max_dense_second_ratio > 0 && max_dense_second_ratio < 1)) {
    return fail("max_dense_second_ratio must be in (0, 1)");
  }
  return true;
}

bool RegistrationHints::IsValid(std::string* error) const {
  auto fail = [&](const std::string& e) { return *error = e, false; };
  if (scale && !(*scale > 0 && std::isfinite(*scale))) return fail("scale hint must be > 0");
  if (!(scale_tolerance >= 0 && scale_tolerance < 1)) return fail("scale_tolerance must be in [0, 1)");
  if (rotation_deg && !std::isfinite(*rotation_deg)) return fail("rotation hint must be finite");
  if (!(rotation_tolerance_deg >= 0 && rotation_tolerance_deg <= 180)) {
    return fail("rotation_tolerance_deg must be in [0, 180]");
  }
  if (prior_center_px && !(prior_radius_px > 0)) return fail("a prior centre needs a radius > 0");
  if (prior_radius_px < 0) return fail("prior_radius_px must be >= 0");
  return true;
}

void ApplyConfidenceGate(const RegisterOptions& o, const RegistrationHints& hints,
                         RegistrationReport* r) {
  auto above = [](double v, double t) { return v <= 0 ? 0.0 : v / (v + t); };       // 0.5 at t
  auto below = [](double v, double t) { return t / (std::max(0.0, v) + t); };      // 0.5 at t
  const double level_residual = r->confidence_terms.count("residual_level_px")
                                    ? r->confidence_terms["residual_level_px"]
                                    : r->residual_px;
  std::map<std::string, double> terms;
  terms["inliers"] = above(r->num_inliers, o.min_inliers);
  terms["inlier_ratio"] = above(r->inlier_ratio, o.min_inlier_ratio);
  terms["coverage"] = above(r->coverage, o.min_coverage);
  terms["margin"] = above(1.0 - r->second_best_ratio, 1.0 - o.max_second_ratio);
  terms["residual"] = below(level_residual, o.max_residual_px);
  terms["dense"] = above(r->dense_score, o.min_dense_score);
  double s_lo = o.min_scale / 1.5, s_hi = o.max_scale * 1.5;
  if (hints.scale) {
    s_lo = *hints.scale / (1 + hints.scale_tolerance) / 1.05;
    s_hi = *hints.scale * (1 + hints.scale_tolerance) * 1.05;
  }
  terms["scale"] = (r->scale >= s_lo && r->scale <= s_hi) ? 1.0 : 0.0;
  const std::string worst = GateVerdict(terms, o.min_confidence, r);
  const double conf = r->confidence;
  r->confidence_terms["residual_level_px"] = level_residual;
  if (r->ok()) return;
  std::ostringstream why;
  why.precision(3);
  if (worst == "inliers") {
    why << "too few inliers (" << r->num_inliers << " < " << o.min_inliers << ")";
  } else if (worst == "inlier_ratio") {
    why << "inlier ratio " << r->inlier_ratio << " under " << o.min_inlier_ratio;
  } else if (worst == "coverage") {
    why << "inliers cover " << r->coverage << " of the query (< " << o.min_coverage << ")";
  } else if (worst == "margin") {
    why << "ambiguous: a distinct hypothesis has " << r->second_best_ratio
        << " of the best's inliers (> " << o.max_second_ratio << ")";
  } else if (worst == "dense") {
    why << "the warped query does not look like the satellite there (dense agreement "
        << r->dense_score << " < " << o.min_dense_score << ")";
  } else if (worst == "residual") {
    why << "residual " << level_residual << " px over " << o.max_residual_px << " px";
  } else {
    why << "implausible scale " << r->scale;
  }
  why << "; confidence " << conf << " < " << o.min_confidence;
  r->reason = why.str();
}

SatelliteIndex::SatelliteIndex(const RasterSource& satellite, const RegisterOptions& options)
    : satellite_(satellite), options_(options), dense_(satellite) {}
SatelliteIndex::~SatelliteIndex() = default;

int SatelliteIndex::MaxLevel() const {
  int l = 0;
  while (std::min(satellite_.Width(), satellite_.Height()) / std::pow(2.0, l + 1) >= 96) ++l;
  return l;
}

const SatelliteIndex::Level& SatelliteIndex::Get(int level, const cv::Rect& region_in) {
  const cv::Rect all(0, 0, satellite_.Width(), satellite_.Height());
  const cv::Rect region = region_in.empty() ? all : (region_in & all);
  const auto key = std::make_tuple(level, region.x, region.y, region.width, region.height);
  auto it = cache_.find(key);
  if (it != cache_.end()) return *it->second;
  auto lv = std::make_unique<Level>();
  lv->level = level;
  lv->factor = std::pow(2.0, level);
  lv->region_full = region;
  const int f = 1 << level;
  // Level pixels of the whole raster: level pixel (i) covers full pixels [i f, (i+1) f).
  const int lx0 = region.x / f, ly0 = region.y / f;
  const int lx1 = (region.x + region.width + f - 1) / f, ly1 = (region.y + region.height + f - 1) / f;
  std::mutex read_mu;
  const RasterSource& sat = satellite_;
  const RegisterOptions& o = options_;
  auto read = [&](int x0, int y0, int w, int h, cv::Mat* grey, cv::Mat* mask) {
    RasterWindow win;
    {
      std::lock_guard<std::mutex> lock(read_mu);
      win = sat.Read((lx0 + x0) * f, (ly0 + y0) * f, w * f, h * f, w, h);
    }
    cv::Mat img = MatFromImageU8(win.image);
    cv::Mat m = win.mask.empty() ? cv::Mat() : MatFromImageU8(win.mask);
    if (!m.empty()) {
      cv::threshold(m, m, 127, 255, cv::THRESH_BINARY);
      m = ErodeMask(m, 3);
    }
    *grey = img.empty() ? cv::Mat() : NormalizeForMatching(img, m, o.clahe_clip_limit, o.clahe_tile_px);
    *mask = m;
  };
  lv->features = DetectFeaturesTiled(lx1 - lx0, ly1 - ly0, read, o.features);
  for (auto& kp : lv->features.keypoints) {
    kp.pt.x += lx0;
    kp.pt.y += ly0;
  }
  lv->index = FeatureIndex(lv->features);
  return *cache_.emplace(key, std::move(lv)).first->second;
}

RegistrationReport Register(const ImageU8& query, const ImageU8& query_mask,
                            const RasterSource& satellite, const RegistrationHints& hints,
                            const RegisterOptions& options, const ProgressCallback& progress,
                            SatelliteIndex* index) {
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument("register options: " + error);
  if (!hints.IsValid(&error)) throw std::invalid_argument("register hints: " + error);
  if (query.empty()) throw std::invalid_argument("register: empty query image");
  if (!query_mask.empty() && (query_mask.width != query.width || query_mask.height != query.height)) {
    throw std::invalid_argument("register: the query mask's size differs from the query's");
  }
  std::unique_ptr<SatelliteIndex> own;
  if (!index) {
    own = std::make_unique<SatelliteIndex>(satellite, options);
    index = own.get();
  }
  Registrar registrar(query, query_mask, index, hints, options, progress);
  RegistrationReport report = registrar.Run();
  ReportProgress(progress, "register", 2, 2, report.status);
  LogInfo("register: " + report.status + " inliers " + std::to_string(report.num_inliers) +
          " confidence " + std::to_string(report.confidence) +
          (report.reason.empty() ? "" : " (" + report.reason + ")"));
  return report;
}

}  // namespace geoalign
