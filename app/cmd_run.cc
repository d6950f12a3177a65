#include "app/cli.h"
#include "app/commands.h"

namespace geoalign {

int RunPipeline(int argc, char** argv) {
  CLI::App app("The whole pipeline: reconstruct, render, register, georef, export", "run");
  CommonFlags common;
  AddCommonFlags(&app, &common);
  std::string images, satellite, out;
  app.add_option("--images", images, "Folder of photos")->required();
  app.add_option("--satellite", satellite, "Georeferenced raster")->required();
  app.add_option("--out", out, "Workspace folder")->required();
  if (auto code = ParseCommandLine(&app, argc, argv)) return *code;
  RequireDirectory(images, "--images");
  RequireReadableFile(satellite, "--satellite");
  NotImplementedYet("geoalign run");
}

}  // namespace geoalign
