#pragma once
// The anchors' prior of a photo (locate/locate.h AnchorFix): the fixes of the
// photos before and after it in capture order, interpolated in capture time.
//
// Order: capture time (EXIF DateTimeOriginal), photos without one after those
// with one, the file name breaking ties (the order of LocatePhotos). With both
// capture times known the position, height and heading are interpolated at
// the photo's time; otherwise halfway. The window: anchor_radius_m plus
// anchor_growth_m_per_s for every second to the nearer anchor
// (sequence_interval_s when a time is missing), at most max_sequence_radius_m.

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "locate/locate.h"
#include "locate/options.h"

namespace geoalign {

// Where a photo lies in capture order.
struct CaptureKey {
  std::optional<double> time_s;
  std::string name;  // file name
};
// Capture-time order (see above).
bool CapturedBefore(const CaptureKey& a, const CaptureKey& b);

struct AnchorPrior {
  LatLon position;
  double radius_m = 0;
  double dt_s = 0;              // to the nearer anchor
  std::optional<double> alt_m;  // interpolated camera height (ellipsoidal)
  // Interpolated heading, when the anchors on both sides have one and agree
  // within `yaw_tolerance_deg`; its tolerance then grows by half their spread.
  std::optional<double> yaw_deg;
  double yaw_spread_deg = 0;
};

class AnchorTimeline {
 public:
  // Reads each anchor's capture time (never throws for an unreadable photo:
  // it has no time).
  explicit AnchorTimeline(const std::vector<AnchorFix>& anchors);
  bool empty() const { return anchors_.empty(); }
  // The prior of a photo at `key`; nullopt without anchors or when the window
  // would exceed max_sequence_radius_m.
  std::optional<AnchorPrior> PriorAt(const CaptureKey& key, const LocateOptions& options) const;

 private:
  struct Entry {
    CaptureKey key;
    AnchorFix fix;
  };
  std::vector<Entry> anchors_;  // capture order
};

}  // namespace geoalign
