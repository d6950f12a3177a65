#include "app/cli.h"
#include "app/commands.h"
#include "app/pipeline_cli.h"
#include "core/subprocess.h"

namespace geoalign {

int RunGeoref(int argc, char** argv) {
  CLI::App app("Render, register and georeference a reconstructed workspace (WS/georef.json)",
               "georef");
  CommonFlags common;
  AddCommonFlags(&app, &common);
  std::string workspace, satellite;
  app.add_option("--workspace", workspace, "Workspace left by reconstruct")->required();
  app.add_option("--satellite", satellite, "Georeferenced raster")->required();
  PipelineOptions options;
  PipelineFlags flags;
  AddPipelineFlags(&app, &options, &flags, /*with_reconstruct=*/false);
  if (auto code = ParseCommandLine(&app, argc, argv)) return *code;
  RequireDirectory(workspace, "--workspace");
  RequireReadableFile(satellite, "--satellite");
  ApplyPipelineFlags(app, flags, common.threads, &options);

  CliSession session(common);
  InstallInterruptHandlers();
  return ReportPipelineResult(RunGeorefPipeline(options, satellite, workspace, session.progress()));
}

}  // namespace geoalign
