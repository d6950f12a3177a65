#pragma once
// `geoalign render` behind its thin CLI (and reusable by the pipeline): pick
// the source, complete the view, render, write IMG.png (RGBA, alpha 0 = no
// data) and IMG.json (the view, docs/workspace.md) atomically.

#include <string>

#include <Eigen/Core>

#include "core/image.h"
#include "core/json_io.h"
#include "core/progress.h"
#include "render/view.h"

namespace geoalign {

struct NadirRenderRequest {
  std::string splats, points, mesh, workspace;           // exactly one
  PartialNadirView view;                                 // what the flags fixed
  Eigen::Vector3f background = Eigen::Vector3f::Zero();  // 0..1
  // For a workspace: "auto" (true ortho, points as splats when the photos
  // cannot be used), "true_ortho" or "points".
  std::string workspace_source = "auto";
  // For a workspace: a splat PLY in the frame of WS/model to render instead
  // (levelled, checked against the model: pipeline/splats_input.h).
  std::string workspace_splats;
  int num_threads = 0;
  bool IsValid(std::string* error) const;
};

struct NadirRenderResult {
  ImageU8 rgba;
  NadirView view;
  std::string frame = "model";  // "leveled" for a workspace
  std::string source;           // splats | points | mesh | true_ortho
  Json figures;                 // counts and timings
  Json options;                 // the effective request (JsonFromNadirRenderRequest)
};

// The request as written under "options" in IMG.json.
Json JsonFromNadirRenderRequest(const NadirRenderRequest& request);

// Throws Error(kBadInput) for unreadable inputs, Error(kUsage) for a bad view.
NadirRenderResult RenderNadir(const NadirRenderRequest& request, const ProgressCallback& progress);

// IMG.png and IMG.json beside it (same stem): the view (core/nadir_view.h),
// the effective options and the PNG's size and hash (NadirImageJson), the
// PNG first, then the JSON (each atomically).
void WriteNadirRender(const std::string& png_path, const NadirRenderResult& result);

}  // namespace geoalign
