#include "app/cli.h"
#include "app/commands.h"

namespace geoalign {

int RunSynth(int argc, char** argv) {
  CLI::App app("Generate a synthetic survey (world, flight photos, satellite image, truth)", "synth");
  CommonFlags common;
  AddCommonFlags(&app, &common);
  std::string out, preset = "test";
  app.add_option("--out", out, "Output folder")->required();
  app.add_option("--preset", preset, "demo or test")->capture_default_str();
  if (auto code = ParseCommandLine(&app, argc, argv)) return *code;
  NotImplementedYet("geoalign synth");
}

}  // namespace geoalign
