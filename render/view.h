#pragma once
// Views of the renderers: the orthographic nadir view of contract.md
// (`geoalign render`; the type and its nadir.json are core/nadir_view.h),
// chosen to cover an extent, and a pinhole view (a core Camera at a pose).

#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/camera.h"
#include "core/nadir_view.h"
#include "core/transforms.h"

namespace geoalign {

// What the user fixed of a view; the rest is chosen to cover an XY extent.
struct PartialNadirView {
  bool has_center = false;
  Eigen::Vector2d center = Eigen::Vector2d::Zero();
  double gsd = 0.0;  // 0 = choose
  int width = 0;     // 0 = choose
  int height = 0;    // 0 = choose
  // When neither gsd nor a size is given: the longer side gets this many pixels.
  int default_long_side = 2048;
  double margin_fraction = 0.0;  // extra border around the extent, per side
  // With a gsd and no size given: the longer side is kept within these many
  // pixels by coarsening or refining the gsd (0 = no bound). A gsd chosen to
  // follow another image's resolution stays a sensible size this way.
  int min_long_side = 0;
  int max_long_side = 0;
};

// Completes `partial` so that the view covers [min, max] (model XY):
// centre = the extent's centre; gsd = the finest that fits the given
// width/height (or long side = default_long_side); width/height = what the
// extent needs at that gsd. Throws Error(kUsage) when the result is invalid
// (e.g. more than kMaxSize pixels) or the extent is empty.
NadirView CompleteNadirView(const PartialNadirView& partial, const Eigen::Vector2d& extent_min,
                            const Eigen::Vector2d& extent_max);

// XY extent of positions (origin + p). `trim_fraction` > 0 drops that
// fraction of the points on each side per axis (robust to outliers).
// Returns false when there are no positions.
bool XYExtent(const std::vector<Eigen::Vector3d>& positions, const Eigen::Vector3d& origin,
              double trim_fraction, Eigen::Vector2d* min, Eigen::Vector2d* max);

// A pinhole view: the camera's width/height are the image size. The
// rasterizer uses fx, fy, cx, cy (COLMAP convention: the top-left pixel's
// centre at (0.5, 0.5)); distortion parameters must be zero (SIMPLE_PINHOLE,
// PINHOLE, or a distorting model with zero coefficients).
struct PinholeView {
  Camera camera;
  Rigid3 cam_from_world;
  double near = 0.2;  // Gaussians nearer than this are culled (as the reference)
  bool IsValid(std::string* error) const;
};

}  // namespace geoalign
