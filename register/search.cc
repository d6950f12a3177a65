// The search of Registrar (registrar.h): scale levels x rotation sectors,
// votes of the matches for the query centre's landing point, RANSAC
// similarities of the strongest vote peaks.

#include <algorithm>
#include <cmath>
#include <tuple>

#include <opencv2/imgproc.hpp>

#include "core/cancel.h"
#include "core/estimators.h"
#include "core/ransac.h"
#include "register/gate.h"
#include "register/image_util.h"
#include "register/registrar.h"

namespace geoalign::internal {

namespace {

// Vote cells: (centre x cell, centre y cell, angle bin of kVoteBinDeg degrees).
constexpr double kVoteBinDeg = 30.0;
constexpr int kVoteBins = 12;  // 360 / kVoteBinDeg
using VoteKey = std::tuple<int, int, int>;
using VoteGrid = std::map<VoteKey, std::vector<int>>;

// The votes of the 3x3x3 cells around `key` (angle bins wrap), by `visit(ids)`.
template <typename Visit>
void ForNeighbourCells(const VoteGrid& grid, const VoteKey& key, Visit visit) {
  for (int dx = -1; dx <= 1; ++dx)
    for (int dy = -1; dy <= 1; ++dy)
      for (int da = -1; da <= 1; ++da) {
        auto it = grid.find({std::get<0>(key) + dx, std::get<1>(key) + dy,
                             (std::get<2>(key) + da + kVoteBins) % kVoteBins});
        if (it != grid.end()) visit(it->second);
      }
}

// Vote peaks: cells by the votes of their neighbourhood (at least min_votes), strongest first.
std::vector<std::pair<int, VoteKey>> VotePeaks(const VoteGrid& grid, int min_votes) {
  std::vector<std::pair<int, VoteKey>> peaks;
  for (const auto& [key, ids] : grid) {
    int n = 0;
    ForNeighbourCells(grid, key,
                      [&](const std::vector<int>& v) { n += static_cast<int>(v.size()); });
    if (n >= min_votes) peaks.push_back({n, key});
  }
  std::sort(peaks.begin(), peaks.end(),
            [](const auto& a, const auto& b) { return a.first > b.first; });
  return peaks;
}

}  // namespace

const QueryLevel& Registrar::QueryAt(double factor) {
  const long key = std::lround(factor * 1e6);
  auto it = query_levels_.find(key);
  if (it != query_levels_.end()) return it->second;
  const Stopwatch t0;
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
  timings_["query_features"] += t0.Seconds();
  return query_levels_.emplace(key, std::move(ql)).first->second;
}

std::vector<double> Registrar::ScaleHypotheses() const {
  if (hints_.scale) return {*hints_.scale};
  if (hints_.satellite_from_query_prior) return {hints_.satellite_from_query_prior->scale};
  std::vector<double> s;
  const double lo = SearchMinScale(o_, std::max(query_bgr_.cols, query_bgr_.rows));
  for (int k = static_cast<int>(std::floor(std::log2(lo) + 1e-9));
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
  c.reserve(n);
  for (int k = 0; k < n; ++k) c.push_back(360.0 * k / n);
  return c;
}

double Registrar::SectorHalfWidth() const {
  if (hints_.rotation_deg) return hints_.rotation_tolerance_deg + o_.hinted_sector_margin_deg;
  if (o_.rotation_steps <= 1) return 181.0;
  return 180.0 / o_.rotation_steps + o_.rotation_sector_margin_deg;
}

bool Registrar::PlausibleScale(double s) const {
  if (hints_.scale) {
    return s >= *hints_.scale / (1 + hints_.scale_tolerance) / o_.hinted_scale_slack &&
           s <= *hints_.scale * (1 + hints_.scale_tolerance) * o_.hinted_scale_slack;
  }
  return s >= SearchMinScale(o_, std::max(query_bgr_.cols, query_bgr_.rows)) / o_.scale_slack &&
         s <= o_.max_scale * o_.scale_slack;
}

bool Registrar::InsidePrior(const Sim2& m, double slack_px) const {
  if (!hints_.prior_center_px) return true;
  return (m * query_center_ - *hints_.prior_center_px).norm() <=
         hints_.prior_radius_px * o_.prior_radius_slack + slack_px;
}

// The satellite level and region, and the query's working size, for scale s
// (w: the query's working size at most); false when the scale is not tried.
bool Registrar::PlanSearchLevel(double s, double w, SearchLevel* out) const {
  const double max_dim = std::max(query_bgr_.cols, query_bgr_.rows);
  const double diagonal = std::hypot(query_bgr_.cols, query_bgr_.rows);
  int level = static_cast<int>(std::lround(std::log2(std::max(1e-9, s / w))));
  {
    double area = static_cast<double>(sat_.Width()) * sat_.Height();
    if (hints_.prior_center_px) {
      const double side = 2 * (hints_.prior_radius_px + s * 0.625 * diagonal);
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
  level = std::clamp(level, 0, levels_.MaxLevel());
  if (!hints_.scale && !hints_.satellite_from_query_prior &&
      s * std::min(query_bgr_.cols, query_bgr_.rows) >
          o_.max_footprint_over_raster * std::max(sat_.Width(), sat_.Height())) {
    return false;  // the query would cover far more than the whole raster
  }
  const double f = std::pow(2.0, level);
  const double qf = std::min(1.0, s / f);
  if (qf * max_dim < o_.min_search_query_px) return false;  // too few satellite pixels
  // The satellite region: all of it, or the prior window plus the footprint.
  cv::Rect region;
  if (hints_.prior_center_px) {
    const double reach = hints_.prior_radius_px + s * 1.25 * 0.5 * diagonal + 32;
    region = WindowAround(*hints_.prior_center_px, reach, sat_.Width(), sat_.Height());
    if (region.empty()) return false;
  }
  *out = {s, level, f, qf, region};
  return true;
}

std::vector<Vote> Registrar::CollectVotes(const QueryLevel& ql, const SatelliteLevels::Level& sl,
                                          const std::vector<Match>& matches,
                                          const Eigen::Vector2d& qc_work) const {
  std::vector<Vote> votes;
  votes.reserve(matches.size());
  const double max_log_scale =
      hints_.scale ? o_.search_vote_octaves_hinted : o_.search_vote_octaves;
  for (const Match& m : matches) {
    const cv::KeyPoint& a = ql.features.keypoints[m.query];
    const cv::KeyPoint& b = sl.features.keypoints[m.satellite];
    // OpenCV keypoint angles grow clockwise on screen (y down): the
    // orientation difference satellite - query of a true match is minus
    // rotation_deg (counter-clockwise). Checked per detector by the tests.
    const double rot_ccw = WrapDegrees360(-static_cast<double>(b.angle - a.angle));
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
  return votes;
}

// RANSAC of one vote peak's matches (src, dst), then the inliers among all of
// the sector's matches and one more refit; the full-frame model when it is
// plausible (scale, sector, prior window, octave of the level).
std::optional<SearchFit> Registrar::FitVotePeak(const SearchLevel& lv,
                                                const std::vector<Eigen::Vector2d>& src,
                                                const std::vector<Eigen::Vector2d>& dst,
                                                const std::vector<Eigen::Vector2d>& all_src,
                                                const std::vector<Eigen::Vector2d>& all_dst,
                                                size_t peak, double centre,
                                                double half_width) const {
  const SimilarityFit fit = FitSimilarityRansac(
      src, dst, o_.ransac_threshold_px, std::min(o_.ransac_max_trials, o_.search_ransac_max_trials),
      o_.seed + peak);
  if (!fit.success) return std::nullopt;
  // Inliers among all of the sector's matches; one more refit, kept whatever its inliers.
  const Sim2Estimator estimator;
  Sim2 level_from_work = fit.target_from_source;
  std::vector<char> mask;
  const int n0 = RansacCountInliers(estimator, all_src, all_dst, o_.ransac_threshold_px,
                                    level_from_work, &mask);
  RansacRefitOptions once;
  once.max_iterations = 1;
  once.accept_fewer = true;
  RansacRefit(estimator, all_src, all_dst, o_.ransac_threshold_px, once, &level_from_work, &mask,
              n0);
  const SimilarityFit full =
      RelabelSimilarity(all_src, all_dst, level_from_work, o_.ransac_threshold_px);
  const Sim2 full_from_level = FullFromLevel(lv.factor, Eigen::Vector2d::Zero());
  const Sim2 model = full_from_level * full.target_from_source * ResizedFromFull(lv.query_factor);
  const double rot_off = std::abs(WrapDegrees180(RotationDegOf(model) - centre));
  if (!PlausibleScale(model.scale) || rot_off > half_width || !InsidePrior(model, 3 * lv.factor)) {
    return std::nullopt;
  }
  if (!hints_.scale &&
      std::abs(std::log2(model.scale / lv.scale)) > o_.max_scale_octaves_from_level) {
    return std::nullopt;
  }
  return SearchFit{model, full.num_inliers, full.rms_px};
}

// One rotation sector of one scale level: its votes' peaks fitted, the two
// strongest distinct fits recorded as hypotheses and candidates (or the
// sector's empty hypothesis). Returns the most inliers found.
int Registrar::SearchSector(const SearchLevel& lv, const std::vector<Vote>& votes, double centre,
                            double half_width, double cell, RegistrationReport* report) {
  RegistrationHypothesis h;
  h.stage = "search";
  h.scale_hypothesis = lv.scale;
  h.sector_deg = centre;
  std::vector<int> in_sector;
  for (int k = 0; k < static_cast<int>(votes.size()); ++k) {
    if (std::abs(WrapDegrees180(-votes[k].angle_deg - centre)) <= half_width)
      in_sector.push_back(k);
  }
  h.num_matches = static_cast<int>(in_sector.size());
  // Vote grid (centre cell x 30-degree angle bin).
  VoteGrid grid;
  std::vector<Eigen::Vector2d> all_src, all_dst;
  for (int k : in_sector) {
    const Vote& v = votes[k];
    const int cx = static_cast<int>(std::floor(v.centre.x() / cell));
    const int cy = static_cast<int>(std::floor(v.centre.y() / cell));
    const int ab = static_cast<int>(std::floor(WrapDegrees360(v.angle_deg) / kVoteBinDeg));
    grid[{cx, cy, ab}].push_back(k);
    all_src.push_back(v.src);
    all_dst.push_back(v.dst);
  }
  const auto peaks = VotePeaks(grid, o_.min_peak_votes);
  const double max_dim = std::max(query_bgr_.cols, query_bgr_.rows);
  std::vector<SearchFit> fitted;
  for (size_t p = 0; p < peaks.size() && static_cast<int>(p) < o_.search_max_peaks; ++p) {
    std::vector<Eigen::Vector2d> src, dst;
    ForNeighbourCells(grid, peaks[p].second, [&](const std::vector<int>& ids) {
      for (int k : ids) {
        src.push_back(votes[k].src);
        dst.push_back(votes[k].dst);
      }
    });
    if (src.size() < 4) continue;
    const std::optional<SearchFit> fit =
        FitVotePeak(lv, src, dst, all_src, all_dst, p, centre, half_width);
    if (!fit) continue;
    bool dup = false;
    for (SearchFit& g : fitted) {
      if (SameAnswer(g.model, fit->model, query_center_,
                     std::max(3 * lv.factor, 0.1 * fit->model.scale * max_dim))) {
        dup = true;
        if (fit->inliers > g.inliers) g = *fit;
      }
    }
    if (!dup) fitted.push_back(*fit);
  }
  std::sort(fitted.begin(), fitted.end(),
            [](const SearchFit& a, const SearchFit& b) { return a.inliers > b.inliers; });
  int best = 0;
  for (size_t k = 0; k < fitted.size() && k < 2; ++k) {
    RegistrationHypothesis hk = h;
    hk.stage = k == 0 ? "search" : "second-place";
    hk.satellite_from_query = fitted[k].model;
    hk.rotation_deg = RotationDegOf(fitted[k].model);
    hk.scale = fitted[k].model.scale;
    hk.num_inliers = fitted[k].inliers;
    candidates_.push_back({fitted[k].model, fitted[k].inliers, fitted[k].rms, lv.factor,
                           static_cast<int>(report->hypotheses.size())});
    best = std::max(best, fitted[k].inliers);
    report->hypotheses.push_back(hk);
  }
  if (fitted.empty()) report->hypotheses.push_back(h);
  return best;
}

void Registrar::Search(RegistrationReport* report) {
  const double max_dim = std::max(query_bgr_.cols, query_bgr_.rows);
  const double w = std::min(1.0, o_.search_query_px / max_dim);
  const std::vector<double> scales = ScaleHypotheses();
  const std::vector<double> sectors = SectorCentres();
  const double half_width = SectorHalfWidth();
  int done = 0;
  for (double s : scales) {
    ThrowIfInterrupted("the registration's scale search");
    ReportProgress(progress_, "register", done++, static_cast<int64_t>(scales.size()),
                   "scale " + std::to_string(s));
    SearchLevel lv;
    if (!PlanSearchLevel(s, w, &lv)) continue;
    const Stopwatch t0;
    const SatelliteLevels::Level& sl = levels_.Get(lv.level, lv.region);
    timings_["satellite_features"] += t0.Seconds();
    const QueryLevel& ql = QueryAt(lv.query_factor);
    const size_t min_features = static_cast<size_t>(o_.min_search_features);
    if (ql.features.size() < min_features || sl.features.size() < min_features) continue;
    const Stopwatch t1;
    MatchOptions mo = o_.matching;
    mo.knn = o_.search_knn;
    const std::vector<Match> matches = MatchFeatures(ql.features, sl.features, sl.index, mo);
    timings_["match"] += t1.Seconds();
    const Stopwatch t2;
    // Every match votes (generalised Hough, as Lowe's object recognition) for
    // the landing point of the query centre, from its own keypoint rotation
    // and scale; per rotation sector the strongest vote peaks are fitted.
    const double cell =
        std::max(o_.vote_cell_px, o_.vote_cell_query_fraction * lv.query_factor * max_dim);
    const Eigen::Vector2d qc_work = ResizedFromFull(lv.query_factor) * query_center_;
    const std::vector<Vote> votes = CollectVotes(ql, sl, matches, qc_work);
    // Hypotheses tried here: every vote cell of the level's region in every sector.
    const double region_area = lv.region.empty() ? static_cast<double>(sat_.Width()) * sat_.Height()
                                                 : static_cast<double>(lv.region.area());
    search_tests_ += static_cast<double>(sectors.size()) *
                     std::max(1.0, region_area / (lv.factor * lv.factor) / (cell * cell));
    int best_here = 0;
    for (double centre : sectors) {
      ThrowIfInterrupted("the registration's rotation sectors");
      best_here = std::max(best_here, SearchSector(lv, votes, centre, half_width, cell, report));
    }
    timings_["ransac"] += t2.Seconds();
    if (best_here >= o_.early_exit_min_inliers &&
        best_here >= o_.early_exit_inlier_ratio * std::max<size_t>(1, ql.features.size())) {
      break;  // clearly good
    }
  }
}

}  // namespace geoalign::internal
