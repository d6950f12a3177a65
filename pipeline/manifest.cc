#include "pipeline/manifest.h"

#include <algorithm>
#include <cstdio>

#include "core/error.h"
#include "core/log.h"

namespace geoalign {

namespace fs = std::filesystem;

std::string FingerprintOf(const std::string& text) {
  uint64_t h = 1469598103934665603ull;
  for (unsigned char c : text) {
    h ^= c;
    h *= 1099511628211ull;
  }
  char buf[17];
  std::snprintf(buf, sizeof(buf), "%016llx", static_cast<unsigned long long>(h));
  return buf;
}

std::string FingerprintOfFiles(const std::vector<fs::path>& files) {
  std::vector<std::string> entries;
  for (const auto& f : files) {
    std::error_code ec;
    const auto size = fs::file_size(f, ec);
    if (ec) {
      entries.push_back(f.string() + ":missing");
      continue;
    }
    const auto mtime = fs::last_write_time(f, ec).time_since_epoch().count();
    entries.push_back(f.string() + ":" + std::to_string(size) + ":" + std::to_string(mtime));
  }
  std::sort(entries.begin(), entries.end());
  std::string all;
  for (const auto& e : entries) all += e + "\n";
  return FingerprintOf(all);
}

Manifest::Manifest(const fs::path& workspace) : path_(workspace / "manifest.json") {
  std::error_code ec;
  if (!fs::exists(path_, ec)) return;
  try {
    const Json j = ReadJsonFile(path_);
    for (const auto& s : j.at("stages")) {
      StageRecord r;
      r.status = s.at("status").get<std::string>();
      r.fingerprint = s.value("fingerprint", "");
      r.time_s = s.value("time_s", 0.0);
      r.reason = s.value("reason", "");
      r.options = s.value("options", Json::object());
      r.figures = s.value("figures", Json::object());
      stages_.emplace_back(s.at("stage").get<std::string>(), r);
    }
  } catch (const std::exception& e) {
    LogWarning(path_.string() + ": unreadable manifest, redoing every stage (" + e.what() + ")");
    stages_.clear();
  }
}

const StageRecord* Manifest::Find(const std::string& stage) const {
  for (const auto& [name, r] : stages_) {
    if (name == stage) return &r;
  }
  return nullptr;
}

StageRecord& Manifest::Get(const std::string& stage) {
  for (auto& [name, r] : stages_) {
    if (name == stage) return r;
  }
  stages_.emplace_back(stage, StageRecord{});
  return stages_.back().second;
}

bool Manifest::IsUpToDate(const std::string& stage, const std::string& fingerprint,
                          const std::vector<fs::path>& outputs) const {
  const StageRecord* r = Find(stage);
  if (!r || r->status != "done" || r->fingerprint != fingerprint) return false;
  for (const auto& o : outputs) {
    std::error_code ec;
    if (!fs::exists(o, ec)) return false;
  }
  return true;
}

void Manifest::MarkRunning(const std::string& stage, const std::string& fingerprint,
                           const Json& options) {
  StageRecord& r = Get(stage);
  r = StageRecord{};
  r.status = "running";
  r.fingerprint = fingerprint;
  r.options = options;
  Save();
}

void Manifest::MarkDone(const std::string& stage, double time_s, const Json& figures) {
  StageRecord& r = Get(stage);
  r.status = "done";
  r.time_s = time_s;
  r.figures = figures;
  r.reason.clear();
  Save();
}

void Manifest::MarkFailed(const std::string& stage, double time_s, const std::string& reason) {
  StageRecord& r = Get(stage);
  r.status = "failed";
  r.time_s = time_s;
  r.reason = reason;
  Save();
}

void Manifest::Clear() {
  stages_.clear();
  Save();
}

void Manifest::Forget(const std::string& stage) {
  const auto it =
      std::find_if(stages_.begin(), stages_.end(), [&](const auto& s) { return s.first == stage; });
  if (it == stages_.end()) return;
  stages_.erase(it);
  Save();
}

Json Manifest::ToJson() const {
  Json stages = Json::array();
  for (const auto& [name, r] : stages_) {
    Json s;
    s["stage"] = name;
    s["status"] = r.status;
    s["fingerprint"] = r.fingerprint;
    s["time_s"] = r.time_s;
    if (!r.reason.empty()) s["reason"] = r.reason;
    s["options"] = r.options;
    s["figures"] = r.figures;
    stages.push_back(std::move(s));
  }
  Json j;
  j["stages"] = std::move(stages);
  return j;
}

void Manifest::Save() const { WriteJsonFileAtomic(path_, ToJson()); }

}  // namespace geoalign
