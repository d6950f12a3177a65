#pragma once
// A trained 3D Gaussian splat model as the render's source (`run --splats`,
// `georef --splats`, or WS/splats.ply): read in the frame of the workspace's
// COLMAP model (WS/model), checked against the model's points, and levelled
// with level.json for the nadir render.

#include <filesystem>
#include <string>

#include "core/json_io.h"
#include "core/scene.h"
#include "reconstruct/workspace.h"

namespace geoalign {

// The splat file the render uses: `flag` when given, else WS/splats.ply
// when it exists, else "" (the true orthophoto).
std::string SplatsForWorkspace(const std::string& flag, const std::filesystem::path& workspace);

// How the splats sit on the model's points (levelled frame): the fraction of
// splat centres inside the points' box (2nd..98th percentiles, grown by a
// quarter on every side), and the ratio of the splats' horizontal extent to
// the points' (same percentiles).
struct SplatFit {
  double inside_fraction = 0;
  double extent_ratio = 0;
  Json ToJson() const;
};
SplatFit MeasureSplatFit(const GaussianSplats& splats_leveled, const PointCloud& points_leveled);

// The splats of `path` (model frame) in the levelled frame of `workspace`.
// Throws BadInput naming `path` when it is unreadable, empty, or does not fit
// the model (fewer than half the splats on the points' box, or an extent
// off by more than a factor of 3): the splats of another model or frame.
GaussianSplats LeveledSplatsFitting(const std::string& path, const LeveledWorkspace& workspace,
                                    SplatFit* fit = nullptr);

}  // namespace geoalign
