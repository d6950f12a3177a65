#include <cstdio>

#include "app/cli.h"
#include "app/commands.h"
#include "core/cancel.h"
#include "core/error.h"
#include "georef/crs.h"
#include "merge/merge.h"

namespace geoalign {

int RunMerge(int argc, char** argv) {
  CLI::App app("Merge georeferenced workspaces into one frame", "merge");
  CommonFlags common;
  AddCommonFlags(&app, &common);
  std::vector<std::string> workspaces;
  std::string out;
  MergeOptions options;
  app.add_option("--workspaces", workspaces, "Georeferenced workspaces")->required();
  app.add_option("--out", out, "Output folder")->required();
  app.add_option("--epsg", options.output_epsg, "Output CRS (default: the first workspace's)");
  app.add_flag("--refine", options.refine, "Tighten the overlap with ICP (before/after reported)");
  app.add_option("--overlap-radius-m", options.overlap_radius_m,
                 "Points within this of the other model count as overlapping")
      ->capture_default_str();
  if (auto code = ParseCommandLine(&app, argc, argv)) return *code;
  if (options.output_epsg != 0) {
    try {
      const CrsTransform crs(options.output_epsg);
    } catch (const std::invalid_argument& e) {
      throw UsageError(std::string("--epsg: ") + e.what());
    }
  }
  std::string why;
  if (!options.IsValid(&why)) throw UsageError(why);
  std::vector<std::filesystem::path> paths;
  for (const auto& ws : workspaces) {
    RequireDirectory(ws, "--workspaces");
    const std::filesystem::path canonical = std::filesystem::weakly_canonical(ws);
    for (const auto& p : paths) {
      if (std::filesystem::weakly_canonical(p) == canonical) {
        throw UsageError("--workspaces: " + ws + " is given twice (its cameras would count twice)");
      }
    }
    if (std::filesystem::weakly_canonical(out) == canonical) {
      throw UsageError("--out " + out + " is one of the --workspaces");
    }
    paths.emplace_back(ws);
  }
  RequireOutputPath(out, "--out", {});
  CliSession session(common);
  InstallInterruptHandlers();  // SIGINT/SIGTERM: stop before the outputs are written (130/143)
  const MergeReport r = MergeWorkspaces(paths, out, options, session.progress());
  int cams = 0;
  for (const auto& m : r.models) cams += m.num_cameras;
  std::printf("merged %zu workspaces (%d cameras) in EPSG:%d; overlap residual %s; %s/merge.json\n",
              r.models.size(), cams, r.epsg,
              r.overlap_residual_m ? (std::to_string(*r.overlap_residual_m) + " m").c_str()
                                   : "none (no overlap)",
              out.c_str());
  std::string with_splats;
  int num_splat_models = 0;
  for (const auto& m : r.models) {
    if (!m.has_splats) continue;
    with_splats += (num_splat_models++ ? ", " : "") + m.workspace;
  }
  if (num_splat_models > 0) {
    std::printf("splats from %d of %zu workspaces (%s): %s/splats.ply\n", num_splat_models,
                r.models.size(), with_splats.c_str(), out.c_str());
  }
  return 0;
}

}  // namespace geoalign
