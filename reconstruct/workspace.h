#pragma once
// Reading what `geoalign reconstruct` left in a workspace, in the project's
// own scene types (core/scene.h), for the renderers and georef.

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "core/scene.h"
#include "core/transforms.h"
#include "reconstruct/colmap_model.h"

namespace geoalign {

struct LeveledWorkspace {
  std::string images_dir;   // where the photos are (from reconstruct.json)
  Sim3 leveled_from_model;  // level.json
  Eigen::Vector4d plane_in_model = Eigen::Vector4d::Zero();
  PointCloud points;               // levelled frame, colours and track lengths
  std::vector<PosedImage> images;  // cam_from_world with world = levelled frame
};

// level.json (docs/workspace.md), the fields the later stages use; written
// by reconstruct (JsonFromLevel). Its one reader: throws Error(kBadInput)
// naming the file when it is missing, not JSON, or `leveled_from_model` is
// not a 4x4 similarity with last row [0, 0, 0, 1].
struct LevelFile {
  Sim3 leveled_from_model;
  std::optional<Eigen::Vector4d> plane_in_model;  // `plane` [a, b, c, d], when present
  // `leveling.tilt_sigma_deg` and `leveling.up_source`, when present (a
  // level.json written before error bars has neither).
  std::optional<double> tilt_sigma_deg;
  std::string up_source;
};
LevelFile ReadLevelJson(const std::filesystem::path& path);

// Point cloud (origin zero, positions as in the model) and posed images
// (paths = images_dir / name) of a COLMAP model.
PointCloud PointCloudFromColmapModel(const ColmapModel& model);
std::vector<PosedImage> PosedImagesFromColmapModel(const ColmapModel& model,
                                                   const std::filesystem::path& images_dir);

// Reads WS/model_leveled, WS/level.json and WS/reconstruct.json. Throws
// Error(kBadInput) naming the missing or malformed file (e.g. "run geoalign
// reconstruct first").
LeveledWorkspace LoadLeveledWorkspace(const std::filesystem::path& workspace);

}  // namespace geoalign
