#pragma once
// Progress through callbacks (design.md). Library code takes a
// ProgressCallback (possibly empty) and calls it; the application turns the
// events into a terminal bar with ETA, JSON lines, or nothing.

#include <cstdint>
#include <cstdio>
#include <functional>
#include <memory>
#include <string>

namespace geoalign {

struct ProgressEvent {
  std::string stage;  // e.g. "extract", "match", "render"
  int64_t done = 0;
  int64_t total = 0;  // 0 when unknown
  std::string message;
};

using ProgressCallback = std::function<void(const ProgressEvent&)>;

inline void ReportProgress(const ProgressCallback& cb, const std::string& stage, int64_t done,
                           int64_t total, const std::string& message = "") {
  if (cb) cb(ProgressEvent{stage, done, total, message});
}

// One JSON object per line: {"stage":..,"done":N,"total":M,"message":".."}.
std::string ProgressEventToJsonLine(const ProgressEvent& event);

// Formats "stage [#####.....] 5/10  ETA 0:12  message" for a terminal.
// `elapsed_s` is the time since the stage's first event.
std::string FormatProgressBar(const ProgressEvent& event, double elapsed_s, int width = 30);

class ProgressSink {
 public:
  virtual ~ProgressSink() = default;
  virtual void Report(const ProgressEvent& event) = 0;
  ProgressCallback Callback() {
    return [this](const ProgressEvent& e) { Report(e); };
  }
};

// Writers for the application. `out` is normally stderr.
std::unique_ptr<ProgressSink> MakeJsonLinesProgress(std::FILE* out);
std::unique_ptr<ProgressSink> MakeTerminalProgress(std::FILE* out);
std::unique_ptr<ProgressSink> MakeNullProgress();

}  // namespace geoalign
