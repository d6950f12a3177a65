#pragma once
// register/ internal: the levels behind SatelliteIndex (register/satellite_index.h).

#include <map>
#include <memory>
#include <tuple>

#include <opencv2/core.hpp>

#include "core/image.h"
#include "register/dense_search.h"
#include "register/features.h"
#include "register/options.h"

namespace geoalign {

class IndexDiskCache;

class SatelliteLevels {
 public:
  // `disk` (may be null) keeps the levels across processes; it outlives this.
  SatelliteLevels(const RasterSource& satellite, const RegisterOptions& options,
                  IndexDiskCache* disk = nullptr);
  DenseLevelCache& dense() { return dense_; }
  int MaxLevel() const;
  struct Level {
    FeatureSet features;  // positions in level pixels of the whole raster
    FeatureIndex index;
  };
  // region_full empty = whole raster.
  const Level& Get(int level, const cv::Rect& region_in);

 private:
  const RasterSource& satellite_;
  RegisterOptions options_;
  IndexDiskCache* disk_;
  std::map<std::tuple<int, int, int, int, int>, std::unique_ptr<Level>> cache_;
  DenseLevelCache dense_;
};

}  // namespace geoalign
