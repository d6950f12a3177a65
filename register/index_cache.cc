#include "register/index_cache.h"

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <system_error>

#include "core/error.h"
#include "core/file_util.h"
#include "core/json_io.h"
#include "core/timer.h"

namespace geoalign {

namespace fs = std::filesystem;

namespace {

constexpr char kMagic[8] = {'G', 'A', 'I', 'D', 'X', 'v', '1', '\n'};
// Bump when what an entry holds or how it is computed changes.
constexpr uint32_t kFormatVersion = 1;
constexpr size_t kMaxProblems = 8;

std::string Hex(uint64_t v) {
  char buf[17];
  std::snprintf(buf, sizeof(buf), "%016llx", static_cast<unsigned long long>(v));
  return buf;
}

template <typename T>
void Put(std::string* out, const T& v) {
  out->append(reinterpret_cast<const char*>(&v), sizeof(T));
}

// Bounds-checked reads of a payload.
class Reader {
 public:
  explicit Reader(const std::string& s) : s_(s) {}
  template <typename T>
  bool Get(T* v) {
    if (s_.size() - pos_ < sizeof(T)) return false;
    std::memcpy(v, s_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return true;
  }
  bool Bytes(void* dst, size_t n) {
    if (s_.size() - pos_ < n) return false;
    std::memcpy(dst, s_.data() + pos_, n);
    pos_ += n;
    return true;
  }
  bool AtEnd() const { return pos_ == s_.size(); }

 private:
  const std::string& s_;
  size_t pos_ = 0;
};

void PutMat(std::string* out, const cv::Mat& m_in) {
  const cv::Mat m = m_in.isContinuous() ? m_in : m_in.clone();
  Put(out, static_cast<int32_t>(m.rows));
  Put(out, static_cast<int32_t>(m.cols));
  Put(out, static_cast<int32_t>(m.type()));
  out->append(reinterpret_cast<const char*>(m.data), m.total() * m.elemSize());
}

bool GetMat(Reader* r, cv::Mat* m) {
  int32_t rows = 0, cols = 0, type = 0;
  if (!r->Get(&rows) || !r->Get(&cols) || !r->Get(&type)) return false;
  if (rows < 0 || cols < 0 || rows > (1 << 20) || cols > (1 << 20) || type < 0 ||
      type >= CV_DEPTH_MAX * CV_CN_MAX) {
    return false;
  }
  if (rows == 0 || cols == 0) {
    *m = cv::Mat();
    return true;
  }
  m->create(rows, cols, type);
  return r->Bytes(m->data, m->total() * m->elemSize());
}

// The options that shape what the index keeps (not the thread counts).
std::string OptionsFingerprint(const RegisterOptions& o) {
  const FeatureOptions& f = o.features;
  char buf[256];
  std::snprintf(
      buf, sizeof(buf), "type=%d kpm=%.17g max=%d cell=%d sift=%.17g tile=%d clahe=%.17g/%d",
      static_cast<int>(f.type), f.keypoints_per_megapixel, f.max_keypoints, f.grid_cell_px,
      f.sift_contrast_threshold, f.tile_px, o.clahe_clip_limit, o.clahe_tile_px);
  return buf;
}

uint64_t HashFileRange(std::ifstream& in, std::streamoff from, size_t bytes) {
  std::string buf(bytes, '\0');
  in.seekg(from);
  in.read(buf.data(), static_cast<std::streamsize>(bytes));
  return Fnv1a64(buf.data(), static_cast<size_t>(in.gcount()));
}

}  // namespace

uint64_t Fnv1a64(const void* data, size_t bytes, uint64_t seed) {
  const auto* p = static_cast<const unsigned char*>(data);
  uint64_t h = seed;
  for (size_t i = 0; i < bytes; ++i) {
    h ^= p[i];
    h *= 1099511628211ull;
  }
  return h;
}

std::string RegionName(const char* what, int level, const cv::Rect& r) {
  return std::string(what) + "_L" + std::to_string(level) + "_" + std::to_string(r.x) + "_" +
         std::to_string(r.y) + "_" + std::to_string(r.width) + "x" + std::to_string(r.height);
}

bool IndexCacheOptions::IsValid(std::string* error) const {
  if (!dir.empty() && raster_path.empty()) {
    *error = "index cache: the raster's file is needed to key the cache";
    return false;
  }
  return true;
}

std::string RasterFileIdentity(const std::string& path) {
  std::error_code ec;
  const fs::path abs = fs::weakly_canonical(fs::absolute(path), ec);
  const uintmax_t size = fs::file_size(path, ec);
  if (ec) throw BadInput(path, "cannot read file: " + ec.message());
  const auto mtime = fs::last_write_time(path, ec);
  if (ec) throw BadInput(path, "cannot read file: " + ec.message());
  std::ifstream in(path, std::ios::binary);
  if (!in) throw BadInput(path, "cannot read file");
  constexpr size_t kBlock = size_t{1} << 20;
  const uint64_t head =
      HashFileRange(in, 0, static_cast<size_t>(std::min<uintmax_t>(size, kBlock)));
  const uintmax_t tail_from = size > kBlock ? size - kBlock : 0;
  const uint64_t tail = HashFileRange(in, static_cast<std::streamoff>(tail_from),
                                      static_cast<size_t>(size - tail_from));
  return abs.string() + "|" + std::to_string(size) + "|" +
         std::to_string(mtime.time_since_epoch().count()) + "|" + Hex(head) + Hex(tail);
}

std::string DefaultIndexCacheDir() {
  if (const char* x = std::getenv("XDG_CACHE_HOME"); x && *x)
    return (fs::path(x) / "geoalign" / "index").string();
  if (const char* h = std::getenv("HOME"); h && *h)
    return (fs::path(h) / ".cache" / "geoalign" / "index").string();
  return "";
}

IndexDiskCache::IndexDiskCache(const IndexCacheOptions& cache, const RegisterOptions& options) {
  if (cache.dir.empty()) {
    report_.reason = "no cache folder";
    return;
  }
  std::string identity;
  try {
    identity = RasterFileIdentity(cache.raster_path);
  } catch (const Error& e) {
    report_.reason = e.what();
    return;
  }
  const std::string keyed =
      "v" + std::to_string(kFormatVersion) + "|" + identity + "|" + OptionsFingerprint(options);
  key_hash_ = Fnv1a64(keyed.data(), keyed.size());
  report_.key = Hex(key_hash_);
  subdir_ = (fs::path(cache.dir) / report_.key).string();
  report_.dir = subdir_;
  std::error_code ec;
  fs::create_directories(subdir_, ec);
  if (ec) {
    report_.reason = subdir_ + ": cannot create folder: " + ec.message();
    return;
  }
  enabled_ = true;
  report_.enabled = true;
  // What the folder is for, for whoever looks into it (never read back).
  const fs::path about = fs::path(subdir_) / "index.json";
  if (!fs::exists(about, ec)) {
    try {
      Json j = {{"format_version", kFormatVersion},
                {"raster", cache.raster_path},
                {"identity", identity},
                {"options", OptionsFingerprint(options)}};
      WriteJsonFileAtomic(about, j);
    } catch (const std::exception& e) {
      Problem(std::string("index.json: ") + e.what());
    }
  }
}

void IndexDiskCache::Problem(const std::string& what) {
  if (report_.problems.size() < kMaxProblems) report_.problems.push_back(what);
}

bool IndexDiskCache::Load(const std::string& name, std::string* payload) {
  if (!enabled_) return false;
  const Stopwatch t;
  const fs::path path = fs::path(subdir_) / (name + ".bin");
  std::error_code ec;
  if (!fs::exists(path, ec)) return false;
  std::string bytes;
  try {
    bytes = ReadFileToString(path);
  } catch (const std::exception& e) {
    std::lock_guard<std::mutex> lock(mu_);
    ++report_.rebuilt;
    Problem(name + ": " + e.what());
    return false;
  }
  Reader r(bytes);
  char magic[8];
  uint32_t version = 0, name_len = 0;
  uint64_t key = 0, len = 0, sum = 0;
  std::string stored_name;
  std::string why;
  if (!r.Bytes(magic, 8) || std::memcmp(magic, kMagic, 8) != 0) {
    why = "not an index file";
  } else if (!r.Get(&version) || version != kFormatVersion) {
    why = "format version " + std::to_string(version) + ", not " + std::to_string(kFormatVersion);
  } else if (!r.Get(&key) || key != key_hash_) {
    why = "another raster or options";
  } else if (!r.Get(&name_len) || name_len > 4096 ||
             !(stored_name.resize(name_len), r.Bytes(stored_name.data(), name_len)) ||
             stored_name != name) {
    why = "another entry";
  } else if (!r.Get(&len) || len > bytes.size()) {
    why = "truncated";
  } else {
    payload->resize(static_cast<size_t>(len));
    if (!r.Bytes(payload->data(), payload->size()) || !r.Get(&sum) || !r.AtEnd()) {
      why = "truncated or overlong";
    } else if (sum != Fnv1a64(payload->data(), payload->size())) {
      why = "checksum mismatch";
    }
  }
  std::lock_guard<std::mutex> lock(mu_);
  if (!why.empty()) {
    ++report_.rebuilt;
    Problem(path.string() + ": " + why + " (rebuilt)");
    return false;
  }
  ++report_.hits;
  report_.bytes_read += static_cast<int64_t>(bytes.size());
  report_.load_s += t.Seconds();
  return true;
}

void IndexDiskCache::Save(const std::string& name, const std::string& payload, double build_s) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    ++report_.built;
    report_.build_s += build_s;
  }
  if (!enabled_) return;
  std::string bytes(kMagic, 8);
  Put(&bytes, kFormatVersion);
  Put(&bytes, key_hash_);
  Put(&bytes, static_cast<uint32_t>(name.size()));
  bytes += name;
  Put(&bytes, static_cast<uint64_t>(payload.size()));
  bytes += payload;
  Put(&bytes, Fnv1a64(payload.data(), payload.size()));
  try {
    // A concurrent writer of the same entry writes the same bytes: whichever
    // rename lands last wins, harmlessly.
    WriteFileAtomic(fs::path(subdir_) / (name + ".bin"), bytes);
    std::lock_guard<std::mutex> lock(mu_);
    report_.bytes_written += static_cast<int64_t>(bytes.size());
  } catch (const std::exception& e) {
    std::lock_guard<std::mutex> lock(mu_);
    ++report_.write_failures;
    Problem(name + ": " + e.what());
  }
}

bool IndexDiskCache::LoadFeatures(const std::string& name, FeatureSet* out) {
  std::string payload;
  if (!Load(name, &payload)) return false;
  Reader r(payload);
  uint8_t binary = 0;
  uint64_t n = 0;
  FeatureSet f;
  bool ok = r.Get(&binary) && r.Get(&n) && n <= payload.size() / 28;
  if (ok) {
    f.binary = binary != 0;
    f.keypoints.resize(static_cast<size_t>(n));
    for (cv::KeyPoint& k : f.keypoints) {
      int32_t octave = 0, class_id = 0;
      ok = ok && r.Get(&k.pt.x) && r.Get(&k.pt.y) && r.Get(&k.size) && r.Get(&k.angle) &&
           r.Get(&k.response) && r.Get(&octave) && r.Get(&class_id);
      k.octave = octave;
      k.class_id = class_id;
    }
    ok = ok && GetMat(&r, &f.descriptors) && r.AtEnd() &&
         (f.descriptors.empty() ? n == 0 : f.descriptors.rows == static_cast<int>(n));
  }
  if (!ok) {
    std::lock_guard<std::mutex> lock(mu_);
    --report_.hits;
    ++report_.rebuilt;
    Problem(name + ": malformed features (rebuilt)");
    return false;
  }
  *out = std::move(f);
  return true;
}

bool IndexDiskCache::LoadMat(const std::string& name, cv::Mat* out) {
  std::string payload;
  if (!Load(name, &payload)) return false;
  Reader r(payload);
  cv::Mat m;
  if (!GetMat(&r, &m) || !r.AtEnd()) {
    std::lock_guard<std::mutex> lock(mu_);
    --report_.hits;
    ++report_.rebuilt;
    Problem(name + ": malformed matrix (rebuilt)");
    return false;
  }
  *out = m;
  return true;
}

void IndexDiskCache::SaveFeatures(const std::string& name, const FeatureSet& f, double build_s) {
  std::string payload;
  if (enabled_) {
    payload.reserve(9 + f.keypoints.size() * 28 + f.descriptors.total() * f.descriptors.elemSize());
    Put(&payload, static_cast<uint8_t>(f.binary ? 1 : 0));
    Put(&payload, static_cast<uint64_t>(f.keypoints.size()));
    for (const cv::KeyPoint& k : f.keypoints) {
      Put(&payload, k.pt.x);
      Put(&payload, k.pt.y);
      Put(&payload, k.size);
      Put(&payload, k.angle);
      Put(&payload, k.response);
      Put(&payload, static_cast<int32_t>(k.octave));
      Put(&payload, static_cast<int32_t>(k.class_id));
    }
    PutMat(&payload, f.descriptors);
  }
  Save(name, payload, build_s);
}

void IndexDiskCache::SaveMat(const std::string& name, const cv::Mat& m, double build_s) {
  std::string payload;
  if (enabled_) PutMat(&payload, m);
  Save(name, payload, build_s);
}

IndexCacheReport IndexDiskCache::report() const {
  std::lock_guard<std::mutex> lock(mu_);
  return report_;
}

}  // namespace geoalign
