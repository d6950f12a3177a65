#include "app/cli.h"
#include "app/commands.h"

namespace geoalign {

int RunBatch(int argc, char** argv) {
  CLI::App app("Run the pipeline on every flight folder of a survey", "batch");
  CommonFlags common;
  AddCommonFlags(&app, &common);
  std::string survey, satellite, out;
  app.add_option("--survey", survey, "Survey folder (one subfolder per flight)")->required();
  app.add_option("--satellite", satellite, "Georeferenced raster")->required();
  app.add_option("--out", out, "Output folder")->required();
  if (auto code = ParseCommandLine(&app, argc, argv)) return *code;
  RequireDirectory(survey, "--survey");
  RequireReadableFile(satellite, "--satellite");
  NotImplementedYet("geoalign batch");
}

}  // namespace geoalign
