#include "core/file_util.h"

#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>

#include "core/error.h"

namespace geoalign {

namespace fs = std::filesystem;

fs::path TemporaryPathFor(const fs::path& final_path) {
  static std::atomic<unsigned> counter{0};
  const std::string stem = final_path.stem().string();
  const std::string ext = final_path.extension().string();
  const std::string name = stem + ".tmp-" + std::to_string(::getpid()) + "-" +
                           std::to_string(counter.fetch_add(1)) + ext;
  return final_path.parent_path() / name;
}

AtomicOutput::AtomicOutput(fs::path final_path)
    : final_path_(std::move(final_path)), temp_path_(TemporaryPathFor(final_path_)) {
  if (final_path_.has_parent_path()) {
    std::error_code ec;
    fs::create_directories(final_path_.parent_path(), ec);
    if (ec)
      throw BadInput(final_path_.parent_path().string(), "cannot create folder: " + ec.message());
  }
}

AtomicOutput::~AtomicOutput() {
  if (!committed_) {
    std::error_code ec;
    fs::remove(temp_path_, ec);
  }
}

void AtomicOutput::Commit() {
  std::error_code ec;
  fs::rename(temp_path_, final_path_, ec);
  if (ec) throw BadInput(final_path_.string(), "cannot write: " + ec.message());
  committed_ = true;
}

void WriteFileAtomic(const fs::path& path, std::string_view bytes) {
  AtomicOutput out(path);
  {
    std::FILE* f = std::fopen(out.temp_path().c_str(), "wb");
    if (!f) throw BadInput(path.string(), std::string("cannot write: ") + std::strerror(errno));
    const size_t written = std::fwrite(bytes.data(), 1, bytes.size(), f);
    const bool flushed = std::fflush(f) == 0;
    const int err = errno;
    const bool closed = std::fclose(f) == 0;
    if (written != bytes.size() || !flushed || !closed) {
      throw BadInput(path.string(), std::string("cannot write: ") + std::strerror(err));
    }
  }
  out.Commit();
}

std::string ReadFileToString(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw BadInput(path.string(), "cannot read file");
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) throw BadInput(path.string(), "read error");
  return ss.str();
}

}  // namespace geoalign
