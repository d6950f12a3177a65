#pragma once
// `geoalign merge`: independently reconstructed and georeferenced workspaces
// put into one frame (one local ENU origin, one output CRS) through their
// satellite alignment; they need not share photos. Where models overlap, the
// surface distance between them is measured (point-to-plane against the
// other model's local plane, PCL kd-tree) and, with `refine`, tightened by
// PCL ICP (before and after reported).
//
// Lives in app/ rather than georef/ because it needs PCL, which georef/ may
// not use (design.md's link table).

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "core/json_io.h"
#include "core/progress.h"

namespace geoalign {

struct MergeOptions {
  int output_epsg = 0;  // 0 = the first workspace's
  bool refine = false;  // ICP of every model onto the first where they overlap
  // Overlap: a point of model A overlaps model B when B has at least
  // `plane_neighbors` points within `overlap_radius_m` of it (or within twice
  // B's own neighbour spacing, when B is sparser than that).
  double overlap_radius_m = 3.0;
  int plane_neighbors = 8;
  int min_overlap_points = 50;
  int icp_max_iterations = 50;
  bool IsValid(std::string* error) const;
};

struct MergeModelSummary {
  std::string workspace;
  int num_cameras = 0;
  int num_points = 0;
  bool has_splats = false;
  std::string splats;  // its splat file (WS/splats.ply or georef.json's splats.source)
};

struct MergePairResidual {
  int a = 0, b = 0;
  int num_overlap_points = 0;
  double median_m = 0;
};

struct MergeReport {
  int epsg = 0;
  double origin_lat = 0, origin_lon = 0, origin_h = 0;
  std::vector<MergeModelSummary> models;
  std::vector<MergePairResidual> pairs;
  std::optional<double> overlap_residual_m;         // after refinement when refined
  std::optional<double> overlap_residual_before_m;  // with --refine
  std::vector<std::string> warnings;
  double time_s = 0;
  Json options;  // the effective MergeOptions
};

// Writes DIR/cameras.csv, DIR/points.ply (output CRS minus `comment offset`),
// DIR/splats.ply (when workspaces hold WS/splats.ply in their model frame) and
// DIR/merge.json. Throws BadInput naming a workspace that is not georeferenced.
MergeReport MergeWorkspaces(const std::vector<std::filesystem::path>& workspaces,
                            const std::filesystem::path& out_dir, const MergeOptions& options,
                            const ProgressCallback& progress);

Json MergeReportToJson(const MergeReport& report);
Json JsonFromMergeOptions(const MergeOptions& options);

}  // namespace geoalign
