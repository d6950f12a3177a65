// The render stage: the nadir view of the levelled model, through the same
// RenderNadir() as `geoalign render --workspace` (the true orthophoto from
// the photos by default, points as splats as the fallback; a trained splat
// model when one is given or WS/splats.ply exists): WS/nadir.png
// (RGBA, alpha 0 where there is no data) and WS/nadir.json.
#include "pipeline/pipeline_stages.h"
#include "pipeline/render_nadir.h"
#include "pipeline/splats_input.h"

namespace geoalign {

namespace fs = std::filesystem;

Json RenderStageOptionsJson(const PipelineOptions& o) {
  return {{"long_side", o.render_long_side}, {"source", o.render_source}, {"splats", o.splats}};
}

Json RunRenderStage(const PipelineOptions& o, const fs::path& ws,
                    const ProgressCallback& progress) {
  NadirRenderRequest request;
  request.workspace = ws.string();
  request.workspace_source = o.render_source;
  request.workspace_splats = SplatsForWorkspace(o.splats, ws);
  request.view.default_long_side = o.render_long_side;
  request.view.margin_fraction = 0.02;
  request.num_threads = o.num_threads;
  const NadirRenderResult result = RenderNadir(request, progress);
  WriteNadirRender((ws / "nadir.png").string(), result);
  Json f = result.figures;
  f["source"] = result.source;
  if (!request.workspace_splats.empty()) f["splats"] = request.workspace_splats;
  f["width"] = result.view.width;
  f["height"] = result.view.height;
  f["gsd_model_units"] = result.view.gsd;
  return f;
}

}  // namespace geoalign
