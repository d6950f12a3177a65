#pragma once
// The satellite's features and orientation fields per pyramid level and
// region, computed on demand through RasterSource::Read (tiles, reduced
// resolution), and kept for further queries against the same raster: in
// memory, and (IndexCacheOptions) in a folder on disk that other processes
// (queries, flights, batch tasks) reuse. Not thread-safe. No OpenCV type
// here: the levels themselves are internal to register/
// (register/satellite_levels.h, register/index_cache.h).

#include <cstddef>  // core/image.h uses size_t
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "core/image.h"
#include "register/options.h"

namespace geoalign {

class SatelliteLevels;
class IndexDiskCache;

// The prepared satellite on disk (docs/workspace.md "The index cache"): one
// subfolder per raster file and options, keyed on the file's absolute path,
// size, modification time and a hash of its first and last MiB, and on the
// options that shape what is kept (CLAHE, the features' type and budget);
// one file per level and region, versioned and checksummed. A file that does
// not verify (stale, truncated, another version) is rebuilt, never trusted;
// writes are atomic (temporary + rename), so concurrent processes at most
// both build an entry and one rename wins. A folder that cannot be written
// leaves the index working in memory only (the report says why).
struct IndexCacheOptions {
  std::string dir;          // empty: memory only
  std::string raster_path;  // the raster file the RasterSource reads (its identity)
  bool IsValid(std::string* error) const;
};

struct IndexCacheReport {
  bool enabled = false;
  std::string dir;     // the raster's subfolder
  std::string key;     // its name: a hash of the identity and the options
  std::string reason;  // why the disk cache is off, when it is
  int hits = 0;        // entries read from disk
  int built = 0;       // entries computed (absent, or rebuilt)
  int rebuilt = 0;     // of those: a file was there and did not verify
  int write_failures = 0;
  std::vector<std::string> problems;  // the first few rebuilds' and failed writes' causes
  double load_s = 0;                  // reading and verifying entries
  double build_s = 0;                 // computing entries (features, fields)
  int64_t bytes_read = 0, bytes_written = 0;
};

// The identity of a raster file as the cache keys it (path, size, mtime,
// hash of the first and last MiB); throws BadInput naming the file when it
// cannot be read.
std::string RasterFileIdentity(const std::string& path);

// The default cache folder: $XDG_CACHE_HOME/geoalign/index, else
// $HOME/.cache/geoalign/index (empty when neither is set).
std::string DefaultIndexCacheDir();

class SatelliteIndex {
 public:
  SatelliteIndex(const RasterSource& satellite, const RegisterOptions& options,
                 const IndexCacheOptions& cache = {});
  ~SatelliteIndex();
  SatelliteIndex(const SatelliteIndex&) = delete;
  SatelliteIndex& operator=(const SatelliteIndex&) = delete;

  const RasterSource& raster() const { return satellite_; }
  // What the disk cache did so far (enabled = false without one).
  IndexCacheReport cache_report() const;
  // register/ internal.
  SatelliteLevels& levels() { return *levels_; }

 private:
  const RasterSource& satellite_;
  std::unique_ptr<IndexDiskCache> disk_;
  std::unique_ptr<SatelliteLevels> levels_;
};

}  // namespace geoalign
