#include "app/cli.h"

#include <unistd.h>

#include <cstdio>
#include <filesystem>

#include "core/error.h"
#include "core/log.h"

namespace geoalign {

void AddCommonFlags(CLI::App* app, CommonFlags* flags) {
  app->add_flag("--json-progress", flags->json_progress,
                "Print progress as one JSON object per line on stderr");
  app->add_flag("-q,--quiet", flags->quiet, "Only warnings and errors");
  app->add_flag("-v,--verbose", flags->verbose, "Debug messages");
  app->add_option("--threads", flags->threads, "Worker threads (0 = all cores)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
}

void AddIndexCacheFlags(CLI::App* app, std::string* dir, bool* off) {
  app->add_option("--index-cache", *dir,
                  "Folder where the satellite's prepared index is kept and reused")
      ->capture_default_str();
  app->add_flag("--no-index-cache", *off, "Prepare the satellite in memory only");
}

std::optional<int> ParseCommandLine(CLI::App* app, int argc, char** argv) {
  try {
    app->parse(argc, argv);
  } catch (const CLI::CallForHelp&) {
    std::fputs(app->help().c_str(), stdout);
    return 0;
  } catch (const CLI::CallForAllHelp&) {
    std::fputs(app->help("", CLI::AppFormatMode::All).c_str(), stdout);
    return 0;
  } catch (const CLI::ParseError& e) {
    std::fprintf(stderr, "error: %s (see '%s --help')\n", e.what(), app->get_name().c_str());
    return static_cast<int>(ExitCode::kUsage);
  }
  return std::nullopt;
}

CliSession::CliSession(const CommonFlags& flags) {
  SetLogLevel(flags.verbose ? LogLevel::kDebug
                            : (flags.quiet ? LogLevel::kWarning : LogLevel::kInfo));
  SetLogSink([](LogLevel level, const std::string& message) {
    std::fprintf(stderr, "%s: %s\n", LogLevelName(level), message.c_str());
  });
  if (flags.json_progress) {
    sink_ = MakeJsonLinesProgress(stderr);
  } else if (!flags.quiet && ::isatty(::fileno(stderr))) {
    sink_ = MakeTerminalProgress(stderr);
  } else {
    sink_ = MakeNullProgress();
  }
  progress_ = sink_->Callback();
}

CliSession::~CliSession() { SetLogSink(nullptr); }

void RequireReadableFile(const std::string& path, const std::string& flag) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) throw BadInput(path, "no such file (" + flag + ")");
  if (std::filesystem::is_directory(path, ec))
    throw BadInput(path, "is a folder, expected a file (" + flag + ")");
  if (::access(path.c_str(), R_OK) != 0) throw BadInput(path, "not readable (" + flag + ")");
}

void RequireDirectory(const std::string& path, const std::string& flag) {
  std::error_code ec;
  if (!std::filesystem::is_directory(path, ec))
    throw BadInput(path, "no such folder (" + flag + ")");
}

void RequireOutputPath(const std::string& path, const std::string& flag,
                       const std::vector<std::string>& inputs) {
  namespace fs = std::filesystem;
  std::error_code ec;
  const fs::path out = fs::weakly_canonical(fs::absolute(path, ec), ec);
  for (const auto& input : inputs) {
    if (input.empty()) continue;
    std::error_code ec2;
    if (fs::weakly_canonical(fs::absolute(input, ec2), ec2) == out && !ec2) {
      std::string message = flag;
      message.append(" ").append(path).append(" is also an input (").append(input);
      message.append("): it would be overwritten");
      throw UsageError(message);
    }
  }
  for (fs::path p = fs::absolute(path, ec).parent_path(); !p.empty(); p = p.parent_path()) {
    if (fs::exists(p, ec)) {
      if (!fs::is_directory(p, ec)) {
        throw BadInput(
            path, "cannot be written: " + p.string() + " is a file, not a folder (" + flag + ")");
      }
      break;
    }
    if (p == p.parent_path()) break;
  }
}

void NotImplementedYet(const std::string& what) {
  throw Error(ExitCode::kInternal, "not implemented yet: " + what);
}

}  // namespace geoalign
