// The render stage: the nadir view of the levelled model (WS/nadir.png, RGBA
// with alpha 0 where there is no data, and WS/nadir.json): the true
// orthophoto from the photos by default, points as splats as the fallback.
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "app/pipeline_stages.h"
#include "core/error.h"
#include "core/file_util.h"
#include "reconstruct/workspace.h"
#include "render/points_to_splats.h"
#include "render/splat_rasterizer.h"
#include "render/true_ortho.h"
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
  Json f;
  ImageU8 rgba;
  std::string source;
  if (o.render_source != "points") {
    ReportProgress(progress, "render", 0, 1, "true orthophoto");
    try {
      TrueOrthoOptions options;
      options.num_threads = o.num_threads;
      TrueOrthoReport tr;
      rgba = TrueOrthoFromReconstruction(lw.points, lw.images, view, HeightFieldOptions(), options, &tr);
      const double coverage = tr.num_pixels > 0 ? double(tr.num_with_data) / tr.num_pixels : 0.0;
      f["true_ortho_coverage"] = coverage;
      f["true_ortho_photos"] = tr.num_photos;
      f["true_ortho_mean_blended"] = tr.mean_blended;
      f["true_ortho_s"] = tr.load_s + tr.surface_s + tr.render_s;
      source = "true_ortho";
      if (coverage < 0.2) {
        if (o.render_source == "true_ortho") {
          throw NoAnswer("true orthophoto covers only " + std::to_string(coverage) + " of the view");
        }
        f["fallback"] = "true orthophoto covered " + std::to_string(coverage) + " of the view";
        source.clear();
      }
    } catch (const Error& e) {
      if (o.render_source == "true_ortho" || e.code() == ExitCode::kBadInput) throw;
      f["fallback"] = std::string("true orthophoto failed: ") + e.what();
    } catch (const std::invalid_argument& e) {
      if (o.render_source == "true_ortho") throw;
      f["fallback"] = std::string("true orthophoto failed: ") + e.what();
    }
  }
  if (source.empty()) {
    ReportProgress(progress, "render", 0, 1, "points as splats");
    PointSplatOptions splat_options;
    splat_options.min_scale = 0.5 * view.gsd;
    splat_options.num_threads = o.num_threads;
    const GaussianSplats splats = SplatsFromPoints(lw.points, splat_options);
    SplatRenderOptions render_options;
    render_options.num_threads = o.num_threads;
    RgbaImageF image;
    const SplatRenderReport rr = RenderSplats(splats, view, render_options, &image);
    rgba = ToRgbaU8(image);
    source = "points";
    f["splats"] = static_cast<int64_t>(splats.size());
    f["splat_render_s"] = rr.preprocess_s + rr.binning_s + rr.composite_s;
  }
  WriteRgbaPng(ws / "nadir.png", rgba);
  WriteNadirViewJson((ws / "nadir.json").string(), view, "leveled", source);
  ReportProgress(progress, "render", 1, 1);

  size_t covered = 0;
  for (size_t i = 3; i < rgba.data.size(); i += 4) covered += rgba.data[i] > 127;
  f["source"] = source;
  f["width"] = view.width;
  f["height"] = view.height;
  f["gsd_model_units"] = view.gsd;
  f["coverage"] = static_cast<double>(covered) / (static_cast<double>(view.width) * view.height);
  return f;
}

}  // namespace geoalign
