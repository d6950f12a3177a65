#include "app/cli.h"
#include "app/commands.h"

namespace geoalign {

int RunGeoref(int argc, char** argv) {
  CLI::App app("Render, register and georeference a reconstructed workspace", "georef");
  CommonFlags common;
  AddCommonFlags(&app, &common);
  std::string workspace, satellite;
  app.add_option("--workspace", workspace, "Workspace left by reconstruct")->required();
  app.add_option("--satellite", satellite, "Georeferenced raster")->required();
  if (auto code = ParseCommandLine(&app, argc, argv)) return *code;
  RequireDirectory(workspace, "--workspace");
  RequireReadableFile(satellite, "--satellite");
  NotImplementedYet("geoalign georef");
}

}  // namespace geoalign
