#include <cstdio>
#include <cstring>

#include "app/commands.h"
#include "core/cancel.h"
#include "core/error.h"
#include "core/huge_pages.h"

namespace geoalign {

const std::vector<Subcommand>& Subcommands() {
  static const std::vector<Subcommand> table = {
      {"synth", "Generate a synthetic survey with known truth", &RunSynth},
      {"reconstruct", "COLMAP structure from motion (CPU), ground plane, levelling",
       &RunReconstruct},
      {"render", "Render a nadir orthographic view of splats, points, a mesh or a workspace",
       &RunRender},
      {"register", "Register a nadir image to a georeferenced satellite raster", &RunRegister},
      {"georef", "Render, register and georeference a reconstructed workspace", &RunGeoref},
      {"run", "The whole pipeline: reconstruct, render, register, georef, export", &RunPipeline},
      {"locate", "Localise every photo on its own against a raster (no SfM)", &RunLocate},
      {"merge", "Merge georeferenced workspaces into one frame", &RunMerge},
      {"batch", "Run the pipeline on every flight folder of a survey", &RunBatch},
      {"version", "Print the version", &RunVersion},
  };
  return table;
}

namespace {

void PrintUsage(std::FILE* out) {
  std::fprintf(out,
               "geoalign: georeference drone reconstructions by registering them to satellite "
               "imagery\n\nUsage: geoalign SUBCOMMAND [OPTIONS]\n\nSubcommands:\n");
  for (const auto& s : Subcommands()) std::fprintf(out, "  %-12s %s\n", s.name, s.summary);
  std::fprintf(out,
               "\n'geoalign SUBCOMMAND --help' lists a subcommand's options.\n"
               "Exit codes: 0 done, 1 internal error, 2 usage error, 3 bad input, "
               "4 no trustworthy answer.\n");
}

}  // namespace

int GeoalignMain(int argc, char** argv) {
  KeepFreedMemory();
  if (argc < 2) {
    PrintUsage(stderr);
    std::fprintf(stderr, "error: missing subcommand\n");
    return static_cast<int>(ExitCode::kUsage);
  }
  const char* name = argv[1];
  if (!std::strcmp(name, "--help") || !std::strcmp(name, "-h") || !std::strcmp(name, "help")) {
    PrintUsage(stdout);
    return 0;
  }
  if (!std::strcmp(name, "--version")) name = "version";
  for (const auto& s : Subcommands()) {
    if (std::strcmp(s.name, name) == 0) return RunGuarded(s.run, argc - 1, argv + 1);
  }
  std::fprintf(stderr, "error: unknown subcommand '%s' (see 'geoalign --help')\n", name);
  return static_cast<int>(ExitCode::kUsage);
}

}  // namespace geoalign
