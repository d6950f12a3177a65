#include "app/cli.h"
#include "app/commands.h"
#include "app/pipeline_cli.h"
#include "core/subprocess.h"

namespace geoalign {

int RunPipeline(int argc, char** argv) {
  CLI::App app("The whole pipeline: reconstruct, render, register, georef, export", "run");
  CommonFlags common;
  AddCommonFlags(&app, &common);
  std::string images, satellite, out;
  app.add_option("--images", images, "Folder of photos")->required();
  app.add_option("--satellite", satellite, "Georeferenced raster")->required();
  app.add_option("--out", out, "Workspace folder (outputs under OUT/outputs)")->required();
  PipelineOptions options;
  PipelineFlags flags;
  AddPipelineFlags(&app, &options, &flags, /*with_reconstruct=*/true);
  if (auto code = ParseCommandLine(&app, argc, argv)) return *code;
  RequireDirectory(images, "--images");
  RequireReadableFile(satellite, "--satellite");
  RequireOutputPath(out, "--out", {images, satellite, options.dem, options.splats});
  ApplyPipelineFlags(app, flags, common.threads, &options);

  CliSession session(common);
  InstallInterruptHandlers();
  return ReportPipelineResult(
      RunWholePipeline(options, images, satellite, out, session.progress()));
}

}  // namespace geoalign
