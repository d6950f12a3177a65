#include "locate/anchors.h"

#include <algorithm>
#include <cmath>

#include "core/transforms.h"
#include "locate/capture_info.h"

namespace geoalign {

bool CapturedBefore(const CaptureKey& a, const CaptureKey& b) {
  if (a.time_s.has_value() != b.time_s.has_value()) return a.time_s.has_value();
  if (a.time_s && *a.time_s != *b.time_s) return *a.time_s < *b.time_s;
  return a.name < b.name;
}

AnchorTimeline::AnchorTimeline(const std::vector<AnchorFix>& anchors) {
  anchors_.reserve(anchors.size());
  for (const AnchorFix& a : anchors) {
    anchors_.push_back({{ReadCaptureInfo(a.path).time_s, a.path.filename().string()}, a});
  }
  std::stable_sort(anchors_.begin(), anchors_.end(),
                   [](const Entry& a, const Entry& b) { return CapturedBefore(a.key, b.key); });
}

namespace {

// Seconds between two photos in capture order (the interval when a time is missing).
double SecondsBetween(const CaptureKey& a, const CaptureKey& b, double interval_s) {
  if (a.time_s && b.time_s) return std::abs(*a.time_s - *b.time_s);
  return interval_s;
}

}  // namespace

std::optional<AnchorPrior> AnchorTimeline::PriorAt(const CaptureKey& key,
                                                   const LocateOptions& options) const {
  if (anchors_.empty()) return std::nullopt;
  const auto next = std::upper_bound(
      anchors_.begin(), anchors_.end(), key,
      [](const CaptureKey& k, const Entry& e) { return CapturedBefore(k, e.key); });
  const Entry* after = next == anchors_.end() ? nullptr : &*next;
  const Entry* before = next == anchors_.begin() ? nullptr : &*(next - 1);
  AnchorPrior p;
  const double interval = options.sequence_interval_s;
  if (before && after) {
    const double da = SecondsBetween(before->key, key, interval);
    const double db = SecondsBetween(key, after->key, interval);
    const double f = da + db > 0 ? da / (da + db) : 0.5;
    const AnchorFix& a = before->fix;
    const AnchorFix& b = after->fix;
    p.position = {a.position.lat + f * (b.position.lat - a.position.lat),
                  a.position.lon + f * (b.position.lon - a.position.lon)};
    if (a.alt_m && b.alt_m) p.alt_m = *a.alt_m + f * (*b.alt_m - *a.alt_m);
    if (a.yaw_deg && b.yaw_deg) {
      const double diff = WrapDegrees180(*b.yaw_deg - *a.yaw_deg);
      if (std::abs(diff) <= options.yaw_tolerance_deg) {
        p.yaw_deg = WrapDegrees360(*a.yaw_deg + f * diff);
        p.yaw_spread_deg = std::abs(diff);
      }
    }
    p.dt_s = std::min(da, db);
  } else {
    const Entry& e = before ? *before : *after;
    p.position = e.fix.position;
    p.alt_m = e.fix.alt_m;
    p.dt_s = before ? SecondsBetween(e.key, key, interval) : SecondsBetween(key, e.key, interval);
  }
  p.radius_m = options.anchor_radius_m + options.anchor_growth_m_per_s * p.dt_s;
  if (p.radius_m > options.max_sequence_radius_m) return std::nullopt;
  return p;
}

}  // namespace geoalign
