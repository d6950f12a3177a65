#include "register/features.h"

#include <algorithm>
#include <cmath>
#include <mutex>
#include <unordered_map>

#include <opencv2/features2d.hpp>
#include <opencv2/flann.hpp>
#include <opencv2/imgproc.hpp>

#include "core/parallel.h"

namespace geoalign {

bool ParseFeatureType(const std::string& name, FeatureType* type) {
  if (name == "sift") return *type = FeatureType::kSift, true;
  if (name == "rootsift") return *type = FeatureType::kRootSift, true;
  if (name == "akaze") return *type = FeatureType::kAkaze, true;
  if (name == "orb") return *type = FeatureType::kOrb, true;
  return false;
}

const char* FeatureTypeName(FeatureType type) {
  switch (type) {
    case FeatureType::kSift:
      return "sift";
    case FeatureType::kRootSift:
      return "rootsift";
    case FeatureType::kAkaze:
      return "akaze";
    case FeatureType::kOrb:
      return "orb";
  }
  return "?";
}

namespace {

void ApplyRootSift(cv::Mat* desc) {
  for (int r = 0; r < desc->rows; ++r) {
    float* d = desc->ptr<float>(r);
    double l1 = 0;
    for (int c = 0; c < desc->cols; ++c) l1 += std::abs(d[c]);
    const float inv = l1 > 0 ? static_cast<float>(1.0 / l1) : 0.f;
    for (int c = 0; c < desc->cols; ++c) d[c] = std::sqrt(std::abs(d[c]) * inv);
  }
}

// Detection on one image with a soft cap on the count.
FeatureSet DetectOne(const cv::Mat& grey, const cv::Mat& mask, const FeatureOptions& o, int cap) {
  FeatureSet fs;
  fs.binary = IsBinaryFeature(o.type);
  cv::Ptr<cv::Feature2D> det;
  switch (o.type) {
    case FeatureType::kSift:
    case FeatureType::kRootSift:
      det = cv::SIFT::create(std::max(1, cap), 3, o.sift_contrast_threshold, 10, 1.6);
      break;
    case FeatureType::kAkaze:
      det = cv::AKAZE::create(cv::AKAZE::DESCRIPTOR_MLDB, 0, 3, 0.0005f);
      break;
    case FeatureType::kOrb:
      det = cv::ORB::create(std::max(1, cap), 1.2f, 8, 19, 0, 2, cv::ORB::HARRIS_SCORE, 31, 10);
      break;
  }
  det->detectAndCompute(grey, mask, fs.keypoints, fs.descriptors);
  if (fs.keypoints.empty()) {
    fs.descriptors = cv::Mat();
    return fs;
  }
  if (o.type == FeatureType::kRootSift) ApplyRootSift(&fs.descriptors);
  if (!fs.binary && fs.descriptors.type() != CV_32F)
    fs.descriptors.convertTo(fs.descriptors, CV_32F);
  return fs;
}

// Keeps the strongest keypoints per grid cell and at most max_keypoints overall.
FeatureSet ApplyBudget(const FeatureSet& in, int width, const FeatureOptions& o) {
  const int cell = std::max(8, o.grid_cell_px);
  const int per_cell =
      std::max(1, static_cast<int>(std::lround(o.keypoints_per_megapixel * cell * cell / 1e6)));
  const int gx = (width + cell - 1) / cell;
  std::unordered_map<int, std::vector<int>> cells;
  for (int i = 0; i < static_cast<int>(in.keypoints.size()); ++i) {
    const cv::Point2f& p = in.keypoints[i].pt;
    const int cx = std::clamp(static_cast<int>(p.x) / cell, 0, gx - 1);
    const int cy = std::max(0, static_cast<int>(p.y) / cell);
    cells[cy * gx + cx].push_back(i);
  }
  std::vector<int> keep;
  for (auto& [key, idx] : cells) {
    std::sort(idx.begin(), idx.end(),
              [&](int a, int b) { return in.keypoints[a].response > in.keypoints[b].response; });
    for (int k = 0; k < std::min<int>(per_cell, idx.size()); ++k) keep.push_back(idx[k]);
  }
  if (static_cast<int>(keep.size()) > o.max_keypoints) {
    std::sort(keep.begin(), keep.end(),
              [&](int a, int b) { return in.keypoints[a].response > in.keypoints[b].response; });
    keep.resize(o.max_keypoints);
  }
  std::sort(keep.begin(), keep.end());
  return SubsetFeatures(in, keep);
}

}  // namespace

FeatureSet SubsetFeatures(const FeatureSet& src, const std::vector<int>& keep) {
  FeatureSet out;
  out.binary = src.binary;
  out.keypoints.reserve(keep.size());
  if (keep.empty()) return out;
  out.descriptors.create(static_cast<int>(keep.size()), src.descriptors.cols,
                         src.descriptors.type());
  for (size_t k = 0; k < keep.size(); ++k) {
    out.keypoints.push_back(src.keypoints[keep[k]]);
    src.descriptors.row(keep[k]).copyTo(out.descriptors.row(static_cast<int>(k)));
  }
  return out;
}

FeatureSet DetectFeaturesTiled(int width, int height, const TileReader& read,
                               const FeatureOptions& o) {
  const int tile = std::max(256, o.tile_px);
  const int overlap = 24;
  const int nx = (width + tile - 1) / tile, ny = (height + tile - 1) / tile;
  std::vector<FeatureSet> parts(static_cast<size_t>(nx) * ny);
  const double tile_cap_factor = 2.5;
  ParallelFor(
      0, static_cast<int64_t>(parts.size()),
      [&](int64_t t, int) {
        const int tx = static_cast<int>(t % nx), ty = static_cast<int>(t / nx);
        const int cx0 = tx * tile, cy0 = ty * tile;
        const int cx1 = std::min(width, cx0 + tile), cy1 = std::min(height, cy0 + tile);
        const int x0 = std::max(0, cx0 - overlap), y0 = std::max(0, cy0 - overlap);
        const int x1 = std::min(width, cx1 + overlap), y1 = std::min(height, cy1 + overlap);
        cv::Mat grey, mask;
        read(x0, y0, x1 - x0, y1 - y0, &grey, &mask);
        if (grey.empty()) return;
        if (!mask.empty() && cv::countNonZero(mask) == 0) return;
        const double area = static_cast<double>(cx1 - cx0) * (cy1 - cy0);
        const int cap =
            static_cast<int>(tile_cap_factor * o.keypoints_per_megapixel * area / 1e6) + 50;
        FeatureSet fs = DetectOne(grey, mask, o, cap);
        std::vector<int> keep;
        for (int i = 0; i < static_cast<int>(fs.keypoints.size()); ++i) {
          cv::KeyPoint& kp = fs.keypoints[i];
          kp.pt.x += x0;
          kp.pt.y += y0;
          if (kp.pt.x >= cx0 && kp.pt.x < cx1 && kp.pt.y >= cy0 && kp.pt.y < cy1) keep.push_back(i);
        }
        parts[t] = SubsetFeatures(fs, keep);
      },
      o.num_threads);
  FeatureSet all;
  all.binary = IsBinaryFeature(o.type);
  std::vector<cv::Mat> descs;
  for (auto& p : parts) {
    if (p.keypoints.empty()) continue;
    all.keypoints.insert(all.keypoints.end(), p.keypoints.begin(), p.keypoints.end());
    descs.push_back(p.descriptors);
  }
  if (!descs.empty()) cv::vconcat(descs, all.descriptors);
  return ApplyBudget(all, width, o);
}

FeatureSet DetectFeatures(const cv::Mat& grey, const cv::Mat& mask, const FeatureOptions& o) {
  if (grey.empty()) return FeatureSet();
  auto read = [&](int x0, int y0, int w, int h, cv::Mat* g, cv::Mat* m) {
    *g = grey(cv::Rect(x0, y0, w, h));
    *m = mask.empty() ? cv::Mat() : mask(cv::Rect(x0, y0, w, h));
  };
  return DetectFeaturesTiled(grey.cols, grey.rows, read, o);
}

FeatureIndex::FeatureIndex(const FeatureSet& train) {
  if (train.keypoints.empty()) return;
  if (train.binary) {
    matcher_ = cv::makePtr<cv::BFMatcher>(cv::NORM_HAMMING);
  } else {
    matcher_ = cv::makePtr<cv::FlannBasedMatcher>(cv::makePtr<cv::flann::KDTreeIndexParams>(4),
                                                  cv::makePtr<cv::flann::SearchParams>(64));
  }
  matcher_->add(std::vector<cv::Mat>{train.descriptors});
  // FLANN's randomised trees draw from OpenCV's per-thread generator, whose
  // state is whatever ran before on this thread: seeded, the same
  // descriptors give the same trees and the same matches.
  cv::theRNG().state = 0x9E3779B97F4A7C15ULL;
  matcher_->train();
}

void FeatureIndex::KnnMatch(const cv::Mat& queries, int k,
                            std::vector<std::vector<cv::DMatch>>* out) const {
  out->clear();
  if (matcher_.empty() || queries.empty()) return;
  matcher_->knnMatch(queries, *out, k);
}

std::vector<Match> MatchFeatures(const FeatureSet& query, const FeatureSet& satellite,
                                 const FeatureIndex& satellite_index, const MatchOptions& o) {
  std::vector<Match> out;
  if (query.keypoints.empty() || satellite.keypoints.size() < 2 || satellite_index.empty()) {
    return out;
  }
  std::vector<std::vector<cv::DMatch>> knn;
  satellite_index.KnnMatch(query.descriptors, std::max(2, o.knn), &knn);
  if (o.knn > 0) {
    for (const auto& m : knn) {
      for (int k = 0; k < std::min<int>(o.knn, m.size()); ++k) {
        out.push_back({m[k].queryIdx, m[k].trainIdx, m[k].distance});
      }
    }
    return out;
  }
  std::vector<Match> candidates;
  for (const auto& m : knn) {
    if (m.empty()) continue;
    if (o.ratio > 0 && m.size() >= 2 && m[0].distance > o.ratio * m[1].distance) continue;
    candidates.push_back({m[0].queryIdx, m[0].trainIdx, m[0].distance});
  }
  if (!o.mutual || candidates.empty()) return candidates;
  // Reverse nearest neighbours of the satellite points that were hit.
  std::vector<int> sat_ids;
  sat_ids.reserve(candidates.size());
  for (const Match& m : candidates) sat_ids.push_back(m.satellite);
  std::sort(sat_ids.begin(), sat_ids.end());
  sat_ids.erase(std::unique(sat_ids.begin(), sat_ids.end()), sat_ids.end());
  cv::Mat rev_desc(static_cast<int>(sat_ids.size()), satellite.descriptors.cols,
                   satellite.descriptors.type());
  for (size_t k = 0; k < sat_ids.size(); ++k) {
    satellite.descriptors.row(sat_ids[k]).copyTo(rev_desc.row(static_cast<int>(k)));
  }
  FeatureIndex query_index(query);
  std::vector<std::vector<cv::DMatch>> rev;
  query_index.KnnMatch(rev_desc, 1, &rev);
  std::unordered_map<int, int> back;
  for (size_t k = 0; k < rev.size(); ++k) {
    if (!rev[k].empty()) back[sat_ids[k]] = rev[k][0].trainIdx;
  }
  for (const Match& m : candidates) {
    auto it = back.find(m.satellite);
    if (it != back.end() && it->second == m.query) out.push_back(m);
  }
  return out;
}

namespace {

inline float DescriptorDistance(const cv::Mat& a, int ia, const cv::Mat& b, int ib, bool binary) {
  if (binary) {
    return static_cast<float>(cv::norm(a.row(ia), b.row(ib), cv::NORM_HAMMING));
  }
  const float* pa = a.ptr<float>(ia);
  const float* pb = b.ptr<float>(ib);
  float s = 0;
  for (int c = 0; c < a.cols; ++c) {
    const float d = pa[c] - pb[c];
    s += d * d;
  }
  return std::sqrt(s);
}

}  // namespace

std::vector<Match> GuidedMatch(const FeatureSet& query,
                               const std::vector<Eigen::Vector2d>& predicted,
                               const std::vector<double>& radius, const FeatureSet& satellite,
                               const MatchOptions& o) {
  std::vector<Match> out;
  const int nq = static_cast<int>(query.keypoints.size());
  const int ns = static_cast<int>(satellite.keypoints.size());
  if (nq == 0 || ns == 0) return out;
  double max_r = 1;
  for (double r : radius) max_r = std::max(max_r, r);
  const double cell = std::max(4.0, std::min(max_r, 64.0));
  std::unordered_map<uint64_t, std::vector<int>> grid;
  // Cells left of or above the origin are negative: shifted as unsigned (a
  // negative left shift is undefined, found by UBSan in scripts/test.sh --sanitize).
  auto key = [](int64_t cx, int64_t cy) {
    return (static_cast<uint64_t>(cx) << 32) ^ (static_cast<uint64_t>(cy) & 0xffffffffu);
  };
  for (int j = 0; j < ns; ++j) {
    const cv::Point2f& p = satellite.keypoints[j].pt;
    grid[key(static_cast<int64_t>(std::floor(p.x / cell)),
             static_cast<int64_t>(std::floor(p.y / cell)))]
        .push_back(j);
  }
  std::vector<int> best_sat(nq, -1);
  std::vector<float> best_dist(nq, 0);
  std::vector<float> sat_best(ns, std::numeric_limits<float>::max());
  std::vector<int> sat_best_query(ns, -1);
  for (int i = 0; i < nq; ++i) {
    const Eigen::Vector2d& c = predicted[i];
    const double r = radius[i];
    if (!std::isfinite(c.x()) || !std::isfinite(c.y())) continue;
    const int64_t cx0 = static_cast<int64_t>(std::floor((c.x() - r) / cell));
    const int64_t cx1 = static_cast<int64_t>(std::floor((c.x() + r) / cell));
    const int64_t cy0 = static_cast<int64_t>(std::floor((c.y() - r) / cell));
    const int64_t cy1 = static_cast<int64_t>(std::floor((c.y() + r) / cell));
    float d1 = std::numeric_limits<float>::max(), d2 = d1;
    int j1 = -1;
    for (int64_t cy = cy0; cy <= cy1; ++cy) {
      for (int64_t cx = cx0; cx <= cx1; ++cx) {
        auto it = grid.find(key(cx, cy));
        if (it == grid.end()) continue;
        for (int j : it->second) {
          const cv::Point2f& p = satellite.keypoints[j].pt;
          const double dx = p.x - c.x(), dy = p.y - c.y();
          if (dx * dx + dy * dy > r * r) continue;
          const float d =
              DescriptorDistance(query.descriptors, i, satellite.descriptors, j, query.binary);
          if (d < sat_best[j]) {
            sat_best[j] = d;
            sat_best_query[j] = i;
          }
          if (d < d1) {
            d2 = d1;
            d1 = d;
            j1 = j;
          } else if (d < d2) {
            d2 = d;
          }
        }
      }
    }
    if (j1 < 0) continue;
    if (o.ratio > 0 && d2 < std::numeric_limits<float>::max() && d1 > o.ratio * d2) continue;
    best_sat[i] = j1;
    best_dist[i] = d1;
  }
  for (int i = 0; i < nq; ++i) {
    if (best_sat[i] < 0) continue;
    if (o.mutual && sat_best_query[best_sat[i]] != i) continue;
    out.push_back({i, best_sat[i], best_dist[i]});
  }
  return out;
}

}  // namespace geoalign
