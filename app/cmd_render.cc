#include <cmath>
#include <sstream>

#include "app/cli.h"
#include "app/commands.h"
#include "core/cancel.h"
#include "core/error.h"
#include "pipeline/render_nadir.h"

namespace geoalign {

namespace {
// "a,b" or "a,b,c" as numbers; usage error naming the flag otherwise.
std::vector<double> ParseList(const std::string& text, size_t n, const std::string& flag) {
  std::vector<double> v;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    try {
      size_t used = 0;
      v.push_back(std::stod(item, &used));
      if (used != item.size()) v.clear();
    } catch (const std::exception&) {
      v.clear();
    }
    if (v.empty()) break;
  }
  if (v.size() != n)
    throw UsageError(flag + " needs " + std::to_string(n) + " comma-separated numbers");
  return v;
}
}  // namespace

int RunRender(int argc, char** argv) {
  CLI::App app("Render a nadir orthographic view", "render");
  CommonFlags common;
  AddCommonFlags(&app, &common);
  NadirRenderRequest r;
  std::string out, center, background = "0,0,0";
  app.add_option("--splats", r.splats, "3D Gaussian splatting PLY");
  app.add_option("--points", r.points, "Coloured point PLY");
  app.add_option("--mesh", r.mesh, "Mesh PLY");
  app.add_option("--workspace", r.workspace,
                 "Workspace left by reconstruct (true ortho, else points)");
  app.add_option("--source", r.workspace_source, "Workspace source: auto, true_ortho or points")
      ->capture_default_str();
  app.add_option("--center", center,
                 "View centre X,Y (model units; default: the source's XY extent)");
  app.add_option("--gsd", r.view.gsd, "Model units per pixel (default: from the size or extent)");
  app.add_option("--width", r.view.width, "Width in pixels (default: from the extent)");
  app.add_option("--height", r.view.height, "Height in pixels (default: from the extent)");
  app.add_option("--background", background, "Background R,G,B (0..255)")->capture_default_str();
  app.add_option("--out", out, "Output PNG (IMG.json is written beside it)")->required();
  if (auto code = ParseCommandLine(&app, argc, argv)) return *code;
  for (const std::string* f : {&r.splats, &r.points, &r.mesh}) {
    if (!f->empty()) RequireReadableFile(*f, "input");
  }
  if (!r.workspace.empty()) RequireDirectory(r.workspace, "--workspace");
  if (!center.empty()) {
    const std::vector<double> c = ParseList(center, 2, "--center");
    r.view.has_center = true;
    r.view.center = Eigen::Vector2d(c[0], c[1]);
  }
  const std::vector<double> bg = ParseList(background, 3, "--background");
  r.background = Eigen::Vector3f(bg[0], bg[1], bg[2]) / 255.0f;
  if (r.view.width < 0 || r.view.height < 0) {
    throw UsageError("--width and --height must be positive");
  }
  if (app.count("--gsd") && !(r.view.gsd > 0 && std::isfinite(r.view.gsd))) {
    throw UsageError("--gsd must be a positive number (leave it out for automatic)");
  }
  // The render and its buffers take tens of bytes per pixel.
  constexpr int kMaxSide = 16384;
  if (r.view.width > kMaxSide || r.view.height > kMaxSide) {
    throw UsageError("--width and --height are at most " + std::to_string(kMaxSide) +
                     " pixels (a render takes tens of bytes per pixel)");
  }
  RequireOutputPath(out, "--out", {r.splats, r.points, r.mesh});
  r.num_threads = common.threads;
  CliSession session(common);
  InstallInterruptHandlers();  // SIGINT/SIGTERM: the render stops between chunks (130/143)
  const NadirRenderResult result = RenderNadir(r, session.progress());
  WriteNadirRender(out, result);
  return 0;
}

}  // namespace geoalign
