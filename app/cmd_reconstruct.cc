#include "app/cli.h"
#include "app/commands.h"

namespace geoalign {

int RunReconstruct(int argc, char** argv) {
  CLI::App app("COLMAP structure from motion on the CPU, ground plane and levelling", "reconstruct");
  CommonFlags common;
  AddCommonFlags(&app, &common);
  std::string images, workspace;
  app.add_option("--images", images, "Folder of photos")->required();
  app.add_option("--workspace", workspace, "Workspace folder")->required();
  if (auto code = ParseCommandLine(&app, argc, argv)) return *code;
  RequireDirectory(images, "--images");
  NotImplementedYet("geoalign reconstruct");
}

}  // namespace geoalign
