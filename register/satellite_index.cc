#include "register/satellite_index.h"

#include <algorithm>
#include <cmath>
#include <mutex>

#include <opencv2/imgproc.hpp>

#include "core/timer.h"
#include "register/image_util.h"
#include "register/index_cache.h"
#include "register/satellite_levels.h"

namespace geoalign {

SatelliteIndex::SatelliteIndex(const RasterSource& satellite, const RegisterOptions& options,
                               const IndexCacheOptions& cache)
    : satellite_(satellite),
      disk_(std::make_unique<IndexDiskCache>(cache, options)),
      levels_(std::make_unique<SatelliteLevels>(satellite, options, disk_.get())) {}
SatelliteIndex::~SatelliteIndex() = default;

IndexCacheReport SatelliteIndex::cache_report() const { return disk_->report(); }

SatelliteLevels::SatelliteLevels(const RasterSource& satellite, const RegisterOptions& options,
                                 IndexDiskCache* disk)
    : satellite_(satellite), options_(options), disk_(disk), dense_(satellite, disk) {}

int SatelliteLevels::MaxLevel() const {
  int l = 0;
  while (std::min(satellite_.Width(), satellite_.Height()) / std::pow(2.0, l + 1) >= 96) ++l;
  return l;
}

const SatelliteLevels::Level& SatelliteLevels::Get(int level, const cv::Rect& region_in) {
  const cv::Rect all(0, 0, satellite_.Width(), satellite_.Height());
  const cv::Rect region = region_in.empty() ? all : (region_in & all);
  const auto key = std::make_tuple(level, region.x, region.y, region.width, region.height);
  auto it = cache_.find(key);
  if (it != cache_.end()) return *it->second;
  auto lv = std::make_unique<Level>();
  const std::string name = RegionName("features", level, region);
  if (disk_ && disk_->LoadFeatures(name, &lv->features)) {
    lv->index = FeatureIndex(lv->features);
    return *cache_.emplace(key, std::move(lv)).first->second;
  }
  const Stopwatch built;
  const int f = 1 << level;
  // Level pixels of the whole raster: level pixel (i) covers full pixels [i f, (i+1) f).
  const int lx0 = region.x / f, ly0 = region.y / f;
  const int lx1 = (region.x + region.width + f - 1) / f,
            ly1 = (region.y + region.height + f - 1) / f;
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
    *grey =
        img.empty() ? cv::Mat() : NormalizeForMatching(img, m, o.clahe_clip_limit, o.clahe_tile_px);
    *mask = m;
  };
  lv->features = DetectFeaturesTiled(lx1 - lx0, ly1 - ly0, read, o.features);
  for (auto& kp : lv->features.keypoints) {
    kp.pt.x += lx0;
    kp.pt.y += ly0;
  }
  if (disk_) disk_->SaveFeatures(name, lv->features, built.Seconds());
  lv->index = FeatureIndex(lv->features);
  return *cache_.emplace(key, std::move(lv)).first->second;
}

}  // namespace geoalign
