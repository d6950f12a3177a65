// The render stage: the nadir view of the levelled model (WS/nadir.png, RGBA
// with alpha 0 where there is no data, and WS/nadir.json).
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "app/pipeline_stages.h"
#include "core/error.h"
#include "core/file_util.h"
#include "reconstruct/workspace.h"
#include "render/points_to_splats.h"
#include "render/splat_rasterizer.h"
#include "render/view.h"

namespace geoalign {

namespace fs = std::filesystem;

Json RenderStageOptionsJson(const PipelineOptions& o) {
  return {{"long_side", o.render_long_side}, {"source", o.render_source}};
}

namespace {
void WriteRgbaPng(const fs::path& path, const ImageU8& rgba) {
  cv::Mat m(rgba.height, rgba.width, CV_8UC4, const_cast<uint8_t*>(rgba.data.data()));
  cv::Mat bgra;
  cv::cvtColor(m, bgra, cv::COLOR_RGBA2BGRA);
  AtomicOutput out(path);
  if (!cv::imwrite(out.temp_path().string(), bgra)) throw BadInput(path.string(), "cannot write PNG");
  out.Commit();
}

}  // namespace

Json RunRenderStage(const PipelineOptions& o, const fs::path& ws, const ProgressCallback& progress) {
  const LeveledWorkspace lw = LoadLeveledWorkspace(ws);
  Eigen::Vector2d lo, hi;
  if (!XYExtent(lw.points.positions, lw.points.origin, 0.01, &lo, &hi)) {
    throw NoAnswer((ws / "model_leveled").string() + ": the model has no points to render");
  }
  PartialNadirView partial;
  partial.default_long_side = o.render_long_side;
  partial.margin_fraction = 0.02;
  const NadirView view = CompleteNadirView(partial, lo, hi);
  ReportProgress(progress, "render", 0, 1, "points as splats");

  PointSplatOptions splat_options;
  splat_options.min_scale = 0.5 * view.gsd;
  splat_options.num_threads = o.num_threads;
  PointSplatReport splat_report;
  const GaussianSplats splats = SplatsFromPoints(lw.points, splat_options, &splat_report);
  SplatRenderOptions render_options;
  render_options.num_threads = o.num_threads;
  RgbaImageF image;
  const SplatRenderReport rr = RenderSplats(splats, view, render_options, &image);
  const ImageU8 rgba = ToRgbaU8(image);
  WriteRgbaPng(ws / "nadir.png", rgba);
  WriteNadirViewJson((ws / "nadir.json").string(), view, "leveled", "points");
  ReportProgress(progress, "render", 1, 1);

  size_t covered = 0;
  for (size_t i = 3; i < rgba.data.size(); i += 4) covered += rgba.data[i] > 127;
  Json f;
  f["source"] = "points";
  f["width"] = view.width;
  f["height"] = view.height;
  f["gsd_model_units"] = view.gsd;
  f["splats"] = static_cast<int64_t>(splats.size());
  f["coverage"] = static_cast<double>(covered) / (static_cast<double>(view.width) * view.height);
  f["render_s"] = rr.preprocess_s + rr.binning_s + rr.composite_s;
  return f;
}

}  // namespace geoalign
