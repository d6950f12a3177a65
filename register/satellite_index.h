#pragma once
// The satellite's features and orientation fields per pyramid level and
// region, computed on demand through RasterSource::Read (tiles, reduced
// resolution), and kept for further queries against the same raster.
// Not thread-safe. No OpenCV type here: the levels themselves are internal to
// register/ (register/satellite_levels.h).

#include <cstddef>  // core/image.h uses size_t
#include <memory>

#include "core/image.h"
#include "register/options.h"

namespace geoalign {

class SatelliteLevels;

class SatelliteIndex {
 public:
  SatelliteIndex(const RasterSource& satellite, const RegisterOptions& options);
  ~SatelliteIndex();
  SatelliteIndex(const SatelliteIndex&) = delete;
  SatelliteIndex& operator=(const SatelliteIndex&) = delete;

  const RasterSource& raster() const { return satellite_; }
  // register/ internal.
  SatelliteLevels& levels() { return *levels_; }

 private:
  const RasterSource& satellite_;
  std::unique_ptr<SatelliteLevels> levels_;
};

}  // namespace geoalign
