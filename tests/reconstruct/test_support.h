#pragma once
// Shared helpers of the reconstruct tests: tiny structurally valid JPEGs, and
// the one real-data reconstruction (brighton) that every test of the binary
// reuses. ctest runs each test in its own process, so the reconstruction is
// cached on disk (ReconstructCacheKey), under a file lock (parallel ctest
// runs wait for the first).

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <string>

#include <gtest/gtest.h>

#include "core/error.h"
#include "core/file_util.h"
#include "core/json_io.h"
#include "reconstruct/reconstruct.h"

namespace geoalign::testing {
namespace fs = std::filesystem;

inline fs::path TestTmp(const std::string& name) {
  const fs::path p = fs::path(GEOALIGN_TEST_TMP_DIR) / name;
  fs::create_directories(p);
  return p;
}

inline fs::path FreshTmp(const std::string& name) {
  const fs::path p = fs::path(GEOALIGN_TEST_TMP_DIR) / name;
  fs::remove_all(p);
  fs::create_directories(p);
  return p;
}

inline fs::path SharedData() { return fs::path(GEOALIGN_SHARED_DATA_DIR); }
inline fs::path BrightonImages() { return SharedData() / "brighton_beach" / "images"; }
inline bool HaveBrighton() { return fs::is_directory(BrightonImages()); }

inline void WriteBytes(const fs::path& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

// A JPEG whose markers are intact (SOI, SOF0 of width x height, SOS, a few
// entropy bytes, EOI); pixels are not decodable, the structure check passes.
inline std::string FakeJpeg(int width, int height, bool with_eoi = true) {
  std::string b = {'\xFF', '\xD8'};
  const char sof[] = {'\xFF', '\xC0', 0, 11, 8,
                      static_cast<char>(height >> 8), static_cast<char>(height & 0xFF),
                      static_cast<char>(width >> 8), static_cast<char>(width & 0xFF),
                      1, 1, 0x11, 0};
  b.append(sof, sizeof(sof));
  const char sos[] = {'\xFF', '\xDA', 0, 8, 1, 1, 0, 0, 63, 0};
  b.append(sos, sizeof(sos));
  b.append("\x12\x34\x56\x78\xFF\x00\x9A", 7);
  if (with_eoi) b.append("\xFF\xD9", 2);
  return b;
}

// Cache key of the expensive runs: the default options and the newest
// modification time of the reconstruct/ sources (a rebuilt test alone does
// not re-run COLMAP; a changed library does).
inline std::string ReconstructCacheKey() {
  long long newest = std::numeric_limits<long long>::min();  // file_clock counts may be negative
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(fs::path(GEOALIGN_SOURCE_DIR) / "reconstruct", ec)) {
    newest = std::max<long long>(newest, e.last_write_time(ec).time_since_epoch().count());
  }
  return std::to_string(newest) + " " + JsonFromReconstructOptions(ReconstructOptions()).dump();
}

struct BrightonRun {
  bool ok = false;
  std::string error;
  fs::path images;     // the test folder (with spaces, a corrupt JPEG and a text file)
  fs::path workspace;
  Json report;         // reconstruct.json
  double time_s = 0;   // of the run that made it
};

// The brighton photos as symlinks in a folder whose path has spaces, plus a
// truncated JPEG and a text file that must be skipped with warnings.
inline fs::path MakeBrightonTestFolder(const fs::path& root) {
  const fs::path dir = root / "brighton photos (with spaces)";
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::string first;
  for (const auto& e : fs::directory_iterator(BrightonImages())) {
    if (e.path().extension() != ".JPG") continue;
    fs::create_symlink(fs::absolute(e.path()), dir / e.path().filename());
    if (first.empty() || e.path().string() < first) first = e.path().string();
  }
  std::ifstream in(first, std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  WriteBytes(dir / "truncated copy.jpg", bytes.substr(0, bytes.size() / 3));
  WriteBytes(dir / "flight notes.txt", "not a photo\n");
  return dir;
}

// A reconstruction made once per build and shared by every test process:
// under a file lock in `root`, `make` runs (and returns the seconds it wants
// reported) when `root/stamp` is missing, holds another ReconstructCacheKey,
// or `workspace` has no reconstruct.json; then `load` reads the result, still
// under the lock. Returns the reported seconds; throws what `make` or `load` throw.
inline double CachedReconstruction(const fs::path& root, const fs::path& workspace,
                                   const std::function<double()>& make, const std::function<void()>& load) {
  const int fd = ::open((root / "lock").c_str(), O_CREAT | O_RDWR, 0644);
  ::flock(fd, LOCK_EX);
  struct Unlock {
    int fd;
    ~Unlock() {
      ::flock(fd, LOCK_UN);
      ::close(fd);
    }
  } unlock{fd};
  const std::string key = ReconstructCacheKey();
  const fs::path stamp = root / "stamp";
  std::string old_key;
  if (std::ifstream s(stamp); s) std::getline(s, old_key);
  if (old_key != key || !fs::exists(workspace / "reconstruct.json")) {
    fs::remove(stamp);
    const double t = make();
    std::ofstream(stamp) << key << "\n" << t << "\n";
  }
  std::ifstream s(stamp);
  std::getline(s, old_key);
  double time_s = 0;
  s >> time_s;
  load();
  return time_s;
}

// RunReconstruction with the default options, timed (seconds).
inline double TimedReconstruction(const fs::path& images, const fs::path& workspace) {
  const auto t0 = std::chrono::steady_clock::now();
  RunReconstruction(ReconstructOptions(), images, workspace);
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

inline const BrightonRun& Brighton() {
  static BrightonRun run = [] {
    BrightonRun r;
    if (!HaveBrighton()) {
      r.error = "no ../shared/data/brighton_beach/images";
      return r;
    }
    const fs::path root = TestTmp("brighton");
    r.images = root / "brighton photos (with spaces)";
    r.workspace = root / "work space";
    try {
      r.time_s = CachedReconstruction(
          root, r.workspace,
          [&] {
            MakeBrightonTestFolder(root);
            return TimedReconstruction(r.images, r.workspace);
          },
          [&] { r.report = ReadJsonFile(r.workspace / "reconstruct.json"); });
      r.ok = true;
    } catch (const std::exception& e) {
      r.error = e.what();
    }
    return r;
  }();
  return run;
}

#define GEOALIGN_REQUIRE_BRIGHTON()                                                   \
  do {                                                                                \
    if (!::geoalign::testing::HaveBrighton()) {                                       \
      GTEST_SKIP() << "needs ../shared/data/brighton_beach/images (absent here)";     \
    }                                                                                 \
    ASSERT_TRUE(::geoalign::testing::Brighton().ok) << ::geoalign::testing::Brighton().error; \
  } while (0)

}  // namespace geoalign::testing
