#include "reconstruct/colmap_driver.h"

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <regex>

#include "core/error.h"
#include "core/log.h"
#include "core/subprocess.h"

namespace geoalign {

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

  SubprocessOptions sub;
  sub.argv = argv;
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
  const auto start = std::chrono::steady_clock::now();
  const SubprocessResult result = RunSubprocess(sub);
  report.time_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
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
