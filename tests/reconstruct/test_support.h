#pragma once
// Shared helpers of the reconstruct tests: tiny structurally valid JPEGs, and
// the one real-data reconstruction (brighton) that every test of the binary
// reuses. ctest runs each test in its own process, so the reconstruction is
// cached on disk (CachedReconstruction, keyed on the code, COLMAP, photos and
// options), under a file lock (parallel ctest runs wait for the first).

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <string>
#include <vector>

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
  const char sof[] = {'\xFF',
                      '\xC0',
                      0,
                      11,
                      8,
                      static_cast<char>(height >> 8),
                      static_cast<char>(height & 0xFF),
                      static_cast<char>(width >> 8),
                      static_cast<char>(width & 0xFF),
                      1,
                      1,
                      0x11,
                      0};
  b.append(sof, sizeof(sof));
  const char sos[] = {'\xFF', '\xDA', 0, 8, 1, 1, 0, 0, 63, 0};
  b.append(sos, sizeof(sos));
  b.append("\x12\x34\x56\x78\xFF\x00\x9A", 7);
  if (with_eoi) b.append("\xFF\xD9", 2);
  return b;
}

// Cache keys of the expensive runs (COLMAP takes minutes): every input that
// changes their result, one "name: value" line each, stored in `root/stamp`
// beside the cache; a different key re-runs. See CachedReconstruction.

// FNV-1a (64 bits) of a file's bytes as 16 hex digits, or "missing".
inline std::string FileHash(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return "missing";
  std::uint64_t h = 14695981039346656037ull;
  std::vector<char> buffer(1 << 20);
  while (in.read(buffer.data(), static_cast<std::streamsize>(buffer.size())) || in.gcount() > 0) {
    for (std::streamsize i = 0; i < in.gcount(); ++i) {
      h = (h ^ static_cast<unsigned char>(buffer[static_cast<size_t>(i)])) * 1099511628211ull;
    }
  }
  char hex[17];
  std::snprintf(hex, sizeof(hex), "%016llx", static_cast<unsigned long long>(h));
  return hex;
}

// `name` as execvp finds it: itself when it holds a '/', else the first PATH match.
inline fs::path FindOnPath(const std::string& name) {
  if (name.find('/') != std::string::npos) return name;
  const char* path = std::getenv("PATH");
  std::string dirs = path ? path : "";
  for (size_t start = 0; start <= dirs.size();) {
    const size_t end = std::min(dirs.find(':', start), dirs.size());
    const fs::path candidate = fs::path(dirs.substr(start, end - start)) / name;
    if (::access(candidate.c_str(), X_OK) == 0) return candidate;
    start = end + 1;
  }
  return name;
}

// The COLMAP that RunReconstruction will call: the first line of `colmap -h`
// ("COLMAP 3.8 -- ...") and a hash of the executable (a rebuilt package).
inline std::string ColmapKey(const std::string& executable) {
  const fs::path exe = FindOnPath(executable);
  std::string first_line = "unknown";
  const std::string cmd = "'" + exe.string() + "' -h 2>&1";
  if (FILE* p = ::popen(cmd.c_str(), "r")) {
    char line[256] = {};
    if (std::fgets(line, sizeof(line), p)) first_line = line;
    ::pclose(p);
  }
  while (!first_line.empty() && (first_line.back() == '\n' || first_line.back() == '\r'))
    first_line.pop_back();
  return first_line + " (" + exe.string() + " " + FileHash(exe) + ")";
}

// Name, size and modification time of each file of `dir` (symlinks followed), sorted by name.
inline std::string FolderKey(const fs::path& dir) {
  std::vector<std::string> entries;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    const auto size = fs::file_size(e.path(), ec);
    const auto mtime = fs::last_write_time(e.path(), ec).time_since_epoch().count();
    entries.push_back(e.path().filename().string() + " " + std::to_string(ec ? 0 : size) + " " +
                      std::to_string(mtime));
  }
  std::sort(entries.begin(), entries.end());
  std::string key;
  for (const auto& e : entries) key += (key.empty() ? "" : ", ") + e;
  return key;
}

// The code of a reconstruction run in this test binary: the archives it links
// (a change in core/ or reconstruct/, a compiler or header upgrade), the COLMAP
// it calls and the options (the default ones).
inline std::string ReconstructCodeKey(const ReconstructOptions& options = ReconstructOptions()) {
  return std::string("geoalign_core: ") + FileHash(GEOALIGN_CORE_LIBRARY) + "\n" +
         "geoalign_reconstruct: " + FileHash(GEOALIGN_RECONSTRUCT_LIBRARY) + "\n" +
         "colmap: " + ColmapKey(options.colmap_executable) + "\n" +
         "options: " + JsonFromReconstructOptions(options).dump() + "\n";
}

// The brighton run: its code and the photos it reads.
inline std::string ReconstructCacheKey(const fs::path& photos) {
  return ReconstructCodeKey() + "photos: " + FolderKey(photos) + "\n";
}

// A synthetic survey made by `geoalign synth --preset NAME`, then reconstructed:
// the program that makes the photos (its hash covers the generator and every
// library) and the preset file of the source tree, then the reconstruction's code.
inline std::string SurveyCacheKey(const std::string& preset) {
  const fs::path preset_file = fs::path(GEOALIGN_SOURCE_DIR) / "samples" / (preset + ".json");
  return std::string("geoalign: ") + FileHash(GEOALIGN_BINARY) + "\n" + "preset " + preset + ": " +
         FileHash(preset_file) + "\n" + ReconstructCodeKey();
}

struct BrightonRun {
  bool ok = false;
  std::string error;
  fs::path images;  // the test folder (with spaces, a corrupt JPEG and a text file)
  fs::path workspace;
  Json report;        // reconstruct.json
  double time_s = 0;  // of the run that made it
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
// reported) when `root/stamp` is missing, holds another `key` (see the cache
// keys above), or `workspace` has no reconstruct.json; then `load` reads the
// result, still under the lock. The stamp is the key's lines, then
// "time_s: SECONDS". Returns the reported seconds; throws what `make` or `load` throw.
inline double CachedReconstruction(const fs::path& root, const fs::path& workspace,
                                   const std::string& key, const std::function<double()>& make,
                                   const std::function<void()>& load) {
  const int fd = ::open((root / "lock").c_str(), O_CREAT | O_RDWR, 0644);
  ::flock(fd, LOCK_EX);
  struct Unlock {
    int fd;
    ~Unlock() {
      ::flock(fd, LOCK_UN);
      ::close(fd);
    }
  } unlock{fd};
  const fs::path stamp = root / "stamp";
  const std::string time_prefix = "time_s: ";
  std::string old_key, line;
  double time_s = 0;
  if (std::ifstream s(stamp); s) {
    while (std::getline(s, line)) {
      if (line.rfind(time_prefix, 0) == 0) {
        time_s = std::atof(line.c_str() + time_prefix.size());
      } else {
        old_key += line + "\n";
      }
    }
  }
  if (old_key != key || !fs::exists(workspace / "reconstruct.json")) {
    fs::remove(stamp);
    time_s = make();
    std::ofstream(stamp) << key << time_prefix << time_s << "\n";
  }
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
          root, r.workspace, ReconstructCacheKey(BrightonImages()),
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

#define GEOALIGN_REQUIRE_BRIGHTON()                                                           \
  do {                                                                                        \
    if (!::geoalign::testing::HaveBrighton()) {                                               \
      GTEST_SKIP() << "needs ../shared/data/brighton_beach/images (absent here)";             \
    }                                                                                         \
    ASSERT_TRUE(::geoalign::testing::Brighton().ok) << ::geoalign::testing::Brighton().error; \
  } while (0)

}  // namespace geoalign::testing
