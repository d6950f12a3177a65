#pragma once
// register/ internal: the disk side of SatelliteIndex (IndexCacheOptions in
// register/satellite_index.h). Entries are named by what they hold (level,
// region, smoothing) inside the raster's subfolder.
//
// File format (little endian): "GAIDXv1\n" magic, uint32 format version,
// uint64 key hash, uint32 name length + the entry's name, uint64 payload
// length, the payload, uint64 FNV-1a hash of the payload. Payloads: a
// FeatureSet (uint8 binary, uint64 n, n x {x, y, size, angle, response
// float32; octave, class_id int32}, then its descriptor matrix), or a matrix
// (int32 rows, cols, OpenCV type, the data row by row).

#include <mutex>
#include <string>

#include <opencv2/core.hpp>

#include "register/features.h"
#include "register/options.h"
#include "register/satellite_index.h"

namespace geoalign {

class IndexDiskCache {
 public:
  // Disabled (report().reason says why) when the options have no folder, the
  // raster file cannot be identified or the folder cannot be created.
  IndexDiskCache(const IndexCacheOptions& cache, const RegisterOptions& options);
  bool enabled() const { return enabled_; }

  // True when `name` was on disk and verified; else false (a file that did
  // not verify is counted and its cause kept; the caller builds and saves).
  bool LoadFeatures(const std::string& name, FeatureSet* out);
  bool LoadMat(const std::string& name, cv::Mat* out);
  // Atomic writes; a failure is counted, never thrown.
  void SaveFeatures(const std::string& name, const FeatureSet& features, double build_s);
  void SaveMat(const std::string& name, const cv::Mat& m, double build_s);

  IndexCacheReport report() const;

 private:
  bool Load(const std::string& name, std::string* payload);
  void Save(const std::string& name, const std::string& payload, double build_s);
  void Problem(const std::string& what);

  bool enabled_ = false;
  std::string subdir_;
  uint64_t key_hash_ = 0;
  mutable std::mutex mu_;
  IndexCacheReport report_;
};

// An entry's name: what, level and region (full-resolution pixels).
std::string RegionName(const char* what, int level, const cv::Rect& region);

// FNV-1a, 64 bit (the cache's key and checksums).
uint64_t Fnv1a64(const void* data, size_t bytes, uint64_t seed = 14695981039346656037ull);

}  // namespace geoalign
