#include "app/cli.h"
#include "app/commands.h"

namespace geoalign {

int RunMerge(int argc, char** argv) {
  CLI::App app("Merge georeferenced workspaces into one frame", "merge");
  CommonFlags common;
  AddCommonFlags(&app, &common);
  std::vector<std::string> workspaces;
  std::string out;
  app.add_option("--workspaces", workspaces, "Georeferenced workspaces")->required();
  app.add_option("--out", out, "Output folder")->required();
  if (auto code = ParseCommandLine(&app, argc, argv)) return *code;
  for (const auto& ws : workspaces) RequireDirectory(ws, "--workspaces");
  NotImplementedYet("geoalign merge");
}

}  // namespace geoalign
