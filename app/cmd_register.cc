#include "app/cli.h"
#include "app/commands.h"

namespace geoalign {

int RunRegister(int argc, char** argv) {
  CLI::App app("Register a nadir image to a georeferenced satellite raster", "register");
  CommonFlags common;
  AddCommonFlags(&app, &common);
  std::string query, satellite, out;
  app.add_option("--query", query, "Nadir image (photo or render)")->required();
  app.add_option("--satellite", satellite, "Georeferenced raster")->required();
  app.add_option("--out", out, "REG.json")->required();
  if (auto code = ParseCommandLine(&app, argc, argv)) return *code;
  RequireReadableFile(query, "--query");
  RequireReadableFile(satellite, "--satellite");
  NotImplementedYet("geoalign register");
}

}  // namespace geoalign
