#include "pipeline/render_nadir.h"

#include <cmath>
#include <filesystem>
#include <utility>

#include "core/error.h"
#include "core/log.h"
#include "core/options.h"
#include "core/ply_io.h"
#include "pipeline/splats_input.h"
#include "reconstruct/workspace.h"
#include "render/image_io.h"
#include "render/mesh_render.h"
#include "render/points_to_splats.h"
#include "render/splat_rasterizer.h"
#include "render/true_ortho.h"

namespace geoalign {

namespace fs = std::filesystem;

namespace {

NadirView ViewFor(const NadirRenderRequest& r, const std::vector<Eigen::Vector3d>& positions,
                  const Eigen::Vector3d& origin, double trim) {
  Eigen::Vector2d lo(1, 1), hi(0, 0);  // empty unless positions exist
  XYExtent(positions, origin, trim, &lo, &hi);
  return CompleteNadirView(r.view, lo, hi);
}

std::vector<Eigen::Vector3d> SplatPositions(const GaussianSplats& s) {
  std::vector<Eigen::Vector3d> p(s.size());
  for (size_t i = 0; i < s.size(); ++i) {
    p[i] = Eigen::Vector3d(s.positions[3 * i], s.positions[3 * i + 1], s.positions[3 * i + 2]);
  }
  return p;
}

void RenderSplatsInto(const GaussianSplats& splats, const NadirRenderRequest& r,
                      NadirRenderResult* out) {
  SplatRenderOptions o;
  o.background = r.background;
  o.num_threads = r.num_threads;
  RgbaImageF img;
  const SplatRenderReport rep = RenderSplats(splats, out->view, o, &img);
  out->rgba = ToRgbaU8(img, r.num_threads);
  out->figures["splats"] = rep.num_splats;
  out->figures["visible"] = rep.num_visible;
  out->figures["render_s"] = rep.preprocess_s + rep.binning_s + rep.composite_s;
  if (rep.num_clipped > 0) {  // the footprint cap (render/splat_rasterizer.h)
    const std::string w = "render: " + std::to_string(rep.num_clipped) + " of " +
                          std::to_string(rep.num_huge) +
                          " splats each covering over 1/16 of the view were clipped (left out "
                          "behind the front ones) to bound the work";
    LogWarning(w);
    out->figures["clipped_splats"] = rep.num_clipped;
    out->figures["warning"] = w;
  }
}

void PointsAsSplats(const PointCloud& cloud, const NadirRenderRequest& r, NadirRenderResult* out) {
  PointSplatOptions po;
  po.min_scale = 0.5 * out->view.gsd;
  po.num_threads = r.num_threads;
  PointSplatReport prep;
  const GaussianSplats splats = SplatsFromPoints(cloud, po, &prep);
  out->figures["points"] = static_cast<int64_t>(prep.num_points);
  out->figures["median_sigma"] = prep.median_sigma;
  RenderSplatsInto(splats, r, out);
  out->source = "points";
}

}  // namespace

bool NadirRenderRequest::IsValid(std::string* error) const {
  const int n = !splats.empty() + !points.empty() + !mesh.empty() + !workspace.empty();
  if (n != 1) return *error = "give exactly one of --splats, --points, --mesh, --workspace", false;
  if (workspace_source != "auto" && workspace_source != "true_ortho" &&
      workspace_source != "points") {
    return *error = "workspace source must be auto, true_ortho or points", false;
  }
  if (!workspace_splats.empty() && workspace.empty()) {
    return *error = "workspace splats need a workspace", false;
  }
  if (!(background.array() >= 0).all() || !(background.array() <= 1).all()) {
    return *error = "background must be 0..255 per channel", false;
  }
  return true;
}

Json JsonFromNadirRenderRequest(const NadirRenderRequest& r) {
  const PartialNadirView& v = r.view;
  Json j;
  for (const auto& [key, path] : {std::pair<const char*, const std::string&>{"splats", r.splats},
                                  {"points", r.points},
                                  {"mesh", r.mesh},
                                  {"workspace", r.workspace}}) {
    if (!path.empty()) j[key] = path;
  }
  j["view"] = {{"center", v.has_center ? Json({v.center.x(), v.center.y()}) : Json()},
               {"gsd", v.gsd},
               {"width", v.width},
               {"height", v.height},
               {"default_long_side", v.default_long_side},
               {"margin_fraction", v.margin_fraction}};
  j["background"] = {r.background.x(), r.background.y(), r.background.z()};
  j["workspace_source"] = r.workspace_source;
  if (!r.workspace_splats.empty()) j["workspace_splats"] = r.workspace_splats;
  j["num_threads"] = r.num_threads;
  return j;
}

NadirRenderResult RenderNadir(const NadirRenderRequest& r, const ProgressCallback& progress) {
  ThrowIfInvalid(r, "render");
  NadirRenderResult out;
  out.figures = Json::object();
  out.options = JsonFromNadirRenderRequest(r);
  ReportProgress(progress, "render", 0, 1);
  if (!r.splats.empty()) {
    const GaussianSplats s = ReadSplatsPly(r.splats);
    out.view = ViewFor(r, SplatPositions(s), s.origin, 0.0);
    out.source = "splats";
    RenderSplatsInto(s, r, &out);
  } else if (!r.points.empty()) {
    const PointCloud cloud = ReadPointsPly(r.points);
    out.view = ViewFor(r, cloud.positions, cloud.origin, 0.0);
    PointsAsSplats(cloud, r, &out);
  } else if (!r.mesh.empty()) {
    const TriangleMesh mesh = ReadMeshPly(r.mesh);
    out.view = ViewFor(r, mesh.vertices, mesh.origin, 0.0);
    MeshRenderOptions mo;
    mo.background = r.background;
    mo.num_threads = r.num_threads;
    out.rgba = RenderMeshNadir(mesh, out.view, mo);
    out.source = "mesh";
  } else {
    const LeveledWorkspace ws = LoadLeveledWorkspace(r.workspace);
    if (ws.points.size() == 0) {
      throw NoAnswer((fs::path(r.workspace) / "model_leveled").string() + ": no points to render");
    }
    out.frame = "leveled";
    out.view = ViewFor(r, ws.points.positions, ws.points.origin, 0.01);
    bool done = false;
    if (!r.workspace_splats.empty()) {  // a trained splat model instead of the photos
      SplatFit fit;
      RenderSplatsInto(LeveledSplatsFitting(r.workspace_splats, ws, &fit), r, &out);
      out.source = "splats";
      out.figures["splat_fit"] = fit.ToJson();
      done = true;
    } else if (r.workspace_source != "points" && !ws.images.empty()) {
      try {
        TrueOrthoOptions to;
        to.num_threads = r.num_threads;
        TrueOrthoReport rep;
        ImageU8 img = TrueOrthoFromReconstruction(ws.points, ws.images, out.view,
                                                  HeightFieldOptions{}, to, &rep);
        if (rep.num_with_data > 0) {
          for (size_t i = 0; i < img.data.size(); i += 4) {
            if (img.data[i + 3] == 0) {
              for (int c = 0; c < 3; ++c) {
                img.data[i + c] = static_cast<uint8_t>(std::lround(r.background[c] * 255));
              }
            }
          }
          out.rgba = std::move(img);
          out.source = "true_ortho";
          out.figures["photos"] = rep.num_photos;
          out.figures["pixels_with_data"] = rep.num_with_data;
          out.figures["mean_photos_blended"] = rep.mean_blended;
          out.figures["render_s"] = rep.surface_s + rep.load_s + rep.render_s;
          done = true;
        } else if (r.workspace_source == "true_ortho") {
          throw NoAnswer("true ortho: no pixel is seen by a photo");
        }
      } catch (const Error& e) {
        if (r.workspace_source == "true_ortho") throw;
        LogWarning(std::string("render: true ortho not possible (") + e.what() +
                   "); rendering the points as splats");
        out.figures["true_ortho_error"] = e.what();
      }
    }
    if (!done) PointsAsSplats(ws.points, r, &out);
  }
  size_t covered = 0;
  for (size_t i = 3; i < out.rgba.data.size(); i += 4) covered += out.rgba.data[i] > 127;
  out.figures["coverage"] =
      static_cast<double>(covered) / (static_cast<double>(out.view.width) * out.view.height);
  ReportProgress(progress, "render", 1, 1);
  return out;
}

void WriteNadirRender(const std::string& png_path, const NadirRenderResult& result) {
  WriteImageAtomic(png_path, result.rgba);
  const std::string json_path = fs::path(png_path).replace_extension(".json").string();
  Json j = JsonFromNadirView(result.view, result.frame, result.source);
  if (!result.options.is_null()) j["options"] = result.options;
  j["image"] = NadirImageJson(png_path);  // which PNG this JSON is of (a kill between the two)
  WriteJsonFileAtomic(json_path, j);
}

}  // namespace geoalign
