#include <cstdio>

#include "app/cli.h"
#include "app/commands.h"
#include "core/subprocess.h"
#include "pipeline/batch.h"

namespace geoalign {

int RunBatch(int argc, char** argv) {
  CLI::App app("Run the pipeline on every flight folder of a survey", "batch");
  CommonFlags common;
  AddCommonFlags(&app, &common);
  std::string survey, out;
  BatchOptions options;
  bool force = false;
  app.add_option("--survey", survey, "Survey folder (one subfolder of photos per flight)")
      ->required();
  app.add_option("--satellite", options.satellite, "Georeferenced raster")->required();
  app.add_option("--out", out, "Output folder (a workspace per flight)")->required();
  app.add_option("--jobs", options.jobs, "Flights run side by side")->capture_default_str();
  app.add_flag("--force", force, "Redo every stage of every flight");
  if (auto code = ParseCommandLine(&app, argc, argv)) return *code;
  RequireDirectory(survey, "--survey");
  RequireReadableFile(options.satellite, "--satellite");
  if (force) options.run_args.push_back("--force");
  if (common.threads > 0)
    options.run_args.insert(options.run_args.end(), {"--threads", std::to_string(common.threads)});

  CliSession session(common);
  InstallInterruptHandlers();
  const BatchReport report = RunBatch(options, survey, out, session.progress());
  int ok = 0;
  for (const auto& f : report.flights) ok += f.status == "ok";
  std::printf("%d of %zu flights georeferenced; summary: %s/summary.html\n", ok,
              report.flights.size(), out.c_str());
  return static_cast<int>(report.exit_code);
}

}  // namespace geoalign
