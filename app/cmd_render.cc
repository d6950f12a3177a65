#include "app/cli.h"
#include "app/commands.h"

namespace geoalign {

int RunRender(int argc, char** argv) {
  CLI::App app("Render a nadir orthographic view", "render");
  CommonFlags common;
  AddCommonFlags(&app, &common);
  std::string splats, points, mesh, workspace, out;
  app.add_option("--splats", splats, "3D Gaussian splatting PLY");
  app.add_option("--points", points, "Coloured point PLY");
  app.add_option("--mesh", mesh, "Mesh PLY");
  app.add_option("--workspace", workspace, "Workspace left by reconstruct");
  app.add_option("--out", out, "Output PNG (IMG.json is written beside it)")->required();
  if (auto code = ParseCommandLine(&app, argc, argv)) return *code;
  NotImplementedYet("geoalign render");
}

}  // namespace geoalign
