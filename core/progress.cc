#include "core/progress.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <mutex>

#include <nlohmann/json.hpp>

namespace geoalign {

std::string ProgressEventToJsonLine(const ProgressEvent& e) {
  nlohmann::ordered_json j;
  j["stage"] = e.stage;
  j["done"] = e.done;
  j["total"] = e.total;
  j["message"] = e.message;
  return j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

namespace {

std::string FormatDuration(double s) {
  if (!std::isfinite(s) || s < 0) return "--:--";
  const long t = static_cast<long>(std::lround(s));
  char buf[32];
  if (t >= 3600) {
    std::snprintf(buf, sizeof(buf), "%ld:%02ld:%02ld", t / 3600, (t / 60) % 60, t % 60);
  } else {
    std::snprintf(buf, sizeof(buf), "%ld:%02ld", t / 60, t % 60);
  }
  return buf;
}

class JsonLinesProgress : public ProgressSink {
 public:
  explicit JsonLinesProgress(std::FILE* out) : out_(out) {}
  void Report(const ProgressEvent& e) override {
    std::lock_guard<std::mutex> lock(mu_);
    std::fprintf(out_, "%s\n", ProgressEventToJsonLine(e).c_str());
    std::fflush(out_);
  }

 private:
  std::FILE* out_;
  std::mutex mu_;
};

class TerminalProgress : public ProgressSink {
 public:
  explicit TerminalProgress(std::FILE* out) : out_(out) {}
  ~TerminalProgress() override {
    if (open_line_) std::fputc('\n', out_);
  }
  void Report(const ProgressEvent& e) override {
    std::lock_guard<std::mutex> lock(mu_);
    const auto now = std::chrono::steady_clock::now();
    if (e.stage != current_stage_) {
      if (open_line_) std::fputc('\n', out_);
      current_stage_ = e.stage;
      stage_start_ = now;
    }
    const double elapsed = std::chrono::duration<double>(now - stage_start_).count();
    std::fprintf(out_, "\r%s\x1b[K", FormatProgressBar(e, elapsed).c_str());
    open_line_ = true;
    if (e.total > 0 && e.done >= e.total) {
      std::fputc('\n', out_);
      open_line_ = false;
      current_stage_.clear();
    }
    std::fflush(out_);
  }

 private:
  std::FILE* out_;
  std::mutex mu_;
  std::string current_stage_;
  std::chrono::steady_clock::time_point stage_start_;
  bool open_line_ = false;
};

class NullProgress : public ProgressSink {
 public:
  void Report(const ProgressEvent&) override {}
};

}  // namespace

std::string FormatProgressBar(const ProgressEvent& e, double elapsed_s, int width) {
  std::string line = e.stage;
  if (e.total > 0) {
    const double frac = std::clamp(static_cast<double>(e.done) / e.total, 0.0, 1.0);
    const int filled = static_cast<int>(std::lround(frac * width));
    line += " [" + std::string(filled, '#') + std::string(width - filled, '.') + "] ";
    line += std::to_string(e.done) + "/" + std::to_string(e.total);
    if (e.done >= e.total) {
      line += "  " + FormatDuration(elapsed_s);
    } else if (e.done > 0) {
      line += "  ETA " + FormatDuration(elapsed_s * (1.0 - frac) / frac);
    } else {
      line += "  ETA --:--";
    }
  } else if (e.done > 0) {
    line += " " + std::to_string(e.done);
  }
  if (!e.message.empty()) line += "  " + e.message;
  return line;
}

std::unique_ptr<ProgressSink> MakeJsonLinesProgress(std::FILE* out) {
  return std::make_unique<JsonLinesProgress>(out);
}
std::unique_ptr<ProgressSink> MakeTerminalProgress(std::FILE* out) {
  return std::make_unique<TerminalProgress>(out);
}
std::unique_ptr<ProgressSink> MakeNullProgress() { return std::make_unique<NullProgress>(); }

}  // namespace geoalign
