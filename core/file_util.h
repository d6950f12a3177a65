#pragma once
// Atomic file output: write to a temporary name in the same folder, then
// rename over the final name, so a reader never sees a half-written file.

#include <filesystem>
#include <string>
#include <string_view>

namespace geoalign {

// A temporary path beside `final_path` that keeps its extension (so writers
// that pick the format from it, e.g. OpenCV or GDAL, still work):
// "dir/name.ext" -> "dir/name.tmp-<pid>-<n>.ext".
std::filesystem::path TemporaryPathFor(const std::filesystem::path& final_path);

// Holds a temporary path; Commit() renames it to the final path. If Commit()
// is never called, the destructor removes the temporary file.
class AtomicOutput {
 public:
  explicit AtomicOutput(std::filesystem::path final_path);
  ~AtomicOutput();
  AtomicOutput(const AtomicOutput&) = delete;
  AtomicOutput& operator=(const AtomicOutput&) = delete;

  const std::filesystem::path& temp_path() const { return temp_path_; }
  const std::filesystem::path& final_path() const { return final_path_; }
  // Throws Error(kBadInput) naming the file when the rename fails.
  void Commit();

 private:
  std::filesystem::path final_path_;
  std::filesystem::path temp_path_;
  bool committed_ = false;
};

// Writes `bytes` atomically; creates the parent folder. Throws Error naming
// the file when it cannot be written (exit 3), e.g. a full disk.
void WriteFileAtomic(const std::filesystem::path& path, std::string_view bytes);

// Reads a whole file; throws Error(kBadInput) naming it when unreadable.
std::string ReadFileToString(const std::filesystem::path& path);

}  // namespace geoalign
