// The render stage: the nadir view of the levelled model, through the same
// RenderNadir() as `geoalign render --workspace` (the true orthophoto from
// the photos by default, points as splats as the fallback; a trained splat
// model when one is given or WS/splats.ply exists): WS/nadir.png
// (RGBA, alpha 0 where there is no data) and WS/nadir.json.
#include <cmath>

#include "pipeline/pipeline_stages.h"
#include "pipeline/render_nadir.h"
#include "pipeline/splats_input.h"

namespace geoalign {

namespace fs = std::filesystem;

Json RenderStageOptionsJson(const PipelineOptions& o) {
  return {{"long_side", o.render_long_side},
          {"source", o.render_source},
          {"splats", o.splats},
          {"follow_scale", o.render_follow_scale},
          {"follow_min_scale", o.render_follow_min_scale},
          {"follow_max_scale", o.render_follow_max_scale},
          {"follow_min_long_side", o.render_follow_min_long_side},
          {"follow_max_long_side", o.render_follow_max_long_side}};
}

NadirView RenderWorkspaceNadir(const PipelineOptions& o, const fs::path& ws, double gsd,
                               const fs::path& png, const ProgressCallback& progress,
                               Json* figures) {
  NadirRenderRequest request;
  request.workspace = ws.string();
  request.workspace_source = o.render_source;
  request.workspace_splats = SplatsForWorkspace(o.splats, ws);
  request.view.default_long_side = o.render_long_side;
  request.view.margin_fraction = 0.02;
  if (gsd > 0) {
    request.view.gsd = gsd;
    request.view.min_long_side = o.render_follow_min_long_side;
    request.view.max_long_side = o.render_follow_max_long_side;
  }
  request.num_threads = o.num_threads;
  const NadirRenderResult result = RenderNadir(request, progress);
  WriteNadirRender(png.string(), result);
  if (figures) {
    *figures = result.figures;
    (*figures)["source"] = result.source;
    if (!request.workspace_splats.empty()) (*figures)["splats"] = request.workspace_splats;
    (*figures)["width"] = result.view.width;
    (*figures)["height"] = result.view.height;
    (*figures)["gsd_model_units"] = result.view.gsd;
  }
  return result.view;
}

bool RenderScaleOffAim(const PipelineOptions& o, double satellite_px_per_render_px) {
  return o.render_follow_scale > 0 && std::isfinite(satellite_px_per_render_px) &&
         satellite_px_per_render_px > 0 &&
         (satellite_px_per_render_px < o.render_follow_min_scale ||
          satellite_px_per_render_px > o.render_follow_max_scale);
}

Json RunRenderStage(const PipelineOptions& o, const fs::path& ws,
                    const ProgressCallback& progress) {
  Json f;
  RenderWorkspaceNadir(o, ws, 0.0, ws / "nadir.png", progress, &f);
  return f;
}

}  // namespace geoalign
