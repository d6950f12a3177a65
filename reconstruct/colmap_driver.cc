#include "reconstruct/colmap_driver.h"

#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <regex>
#include <stdexcept>

#include "core/error.h"
#include "core/log.h"
#include "core/subprocess.h"
#include "core/timer.h"

namespace geoalign {

namespace {

// `name` as run by execvp: a path when it holds a '/', else the first
// executable of that name on PATH; empty when none.
std::string FindExecutable(const std::string& name) {
  if (name.empty()) return {};
  if (name.find('/') != std::string::npos) return ::access(name.c_str(), X_OK) == 0 ? name : "";
  const char* path = std::getenv("PATH");
  std::string dirs = path ? path : "/usr/local/bin:/usr/bin:/bin";
  size_t start = 0;
  while (start <= dirs.size()) {
    const size_t end = std::min(dirs.find(':', start), dirs.size());
    const std::string dir = dirs.substr(start, end - start);
    std::string candidate = (dir.empty() ? "." : dir) + "/" + name;
    if (::access(candidate.c_str(), X_OK) == 0) return candidate;
    start = end + 1;
  }
  return {};
}

}  // namespace

std::optional<ColmapProgress> ParseColmapProgressLine(const std::string& line) {
  // Cheap pre-filter: most lines carry no progress.
  if (line.find("Processed file [") == std::string::npos &&
      line.find("Matching block [") == std::string::npos &&
      line.find("Matching image [") == std::string::npos &&
      line.find("Registering image #") == std::string::npos) {
    return std::nullopt;
  }
  static const std::regex kProcessed(R"(Processed file \[(\d+)/(\d+)\])");
  static const std::regex kBlock(R"(Matching block \[(\d+)/(\d+), (\d+)/(\d+)\])");
  static const std::regex kImage(R"(Matching image \[(\d+)/(\d+)\])");
  static const std::regex kRegistering(R"(Registering image #\d+ \((\d+)\))");
  std::smatch m;
  if (std::regex_search(line, m, kProcessed) || std::regex_search(line, m, kImage)) {
    return ColmapProgress{std::stoll(m[1]), std::stoll(m[2])};
  }
  if (std::regex_search(line, m, kBlock)) {
    const int64_t a = std::stoll(m[1]), b = std::stoll(m[3]), nb = std::stoll(m[4]);
    return ColmapProgress{(a - 1) * nb + b, std::stoll(m[2]) * nb};
  }
  if (std::regex_search(line, m, kRegistering)) return ColmapProgress{std::stoll(m[1]), 0};
  return std::nullopt;
}

ColmapStageReport RunColmapStage(const std::string& stage, const std::vector<std::string>& argv,
                                 const std::string& log_path, int64_t total_hint,
                                 const ProgressCallback& progress) {
  ColmapStageReport report;
  report.stage = stage;
  report.argv = argv;
  report.log_path = log_path;
  std::error_code ec;
  std::filesystem::create_directories(std::filesystem::path(log_path).parent_path(), ec);
  std::filesystem::remove(log_path, ec);  // a fresh log per run

  std::string command_line;
  for (const auto& a : argv) command_line += (command_line.empty() ? "" : " ") + a;
  LogDebug("running: " + command_line);

  if (argv.empty()) throw std::invalid_argument("RunColmapStage: empty argv");
  const std::string program = FindExecutable(argv[0]);
  if (program.empty()) {
    throw BadInput(argv[0],
                   "cannot run COLMAP (not found or not executable); install the "
                   "'colmap' package or pass its path");
  }
  SubprocessOptions sub;
  sub.argv = argv;
  sub.argv[0] = program;
  // COLMAP writes progress through C stdio, block-buffered into a pipe:
  // line-buffer it (coreutils stdbuf) so progress arrives as it happens.
  static const std::string stdbuf = FindExecutable("stdbuf");
  if (!stdbuf.empty()) sub.argv.insert(sub.argv.begin(), {stdbuf, "-oL", "-eL"});
  sub.log_path = log_path;
  sub.tail_lines = 12;
  int64_t last_total = total_hint;
  sub.on_line = [&](const std::string& line) {
    if (auto p = ParseColmapProgressLine(line)) {
      report.progress_done = p->done;
      last_total = p->total > 0 ? p->total : total_hint;
      ReportProgress(progress, stage, p->done, last_total);
    }
  };
  ReportProgress(progress, stage, 0, total_hint, "colmap " + (argv.size() > 1 ? argv[1] : ""));
  auto children_cpu = [] {
    rusage u{};
    ::getrusage(RUSAGE_CHILDREN, &u);
    return u.ru_utime.tv_sec + u.ru_stime.tv_sec + 1e-6 * (u.ru_utime.tv_usec + u.ru_stime.tv_usec);
  };
  const double cpu_before = children_cpu();
  const Stopwatch watch;
  const SubprocessResult result = RunSubprocess(sub);
  report.cpu_time_s = children_cpu() - cpu_before;
  report.time_s = watch.Seconds();
  report.exit_code = result.exit_code;
  if (!result.started) {
    throw BadInput(argv.empty() ? "colmap" : argv[0],
                   "cannot run COLMAP (" + result.error + "); install the 'colmap' package");
  }
  if (result.interrupted) {
    throw NoAnswer("COLMAP " + stage + " interrupted; partial output in " + log_path);
  }
  if (!result.Succeeded()) {
    const std::string how = result.term_signal != 0
                                ? "killed by signal " + std::to_string(result.term_signal)
                                : "exit code " + std::to_string(result.exit_code);
    throw NoAnswer("COLMAP " + stage + " failed (" + how + "), see " + log_path + ": " +
                   result.TailText());
  }
  ReportProgress(progress, stage, report.progress_done, last_total, "done");
  return report;
}

}  // namespace geoalign
