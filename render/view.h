#pragma once
// Views of the renderers: the orthographic nadir view of contract.md
// (`geoalign render`) with its nadir.json form (docs/workspace.md), and a
// pinhole view (a core Camera at a pose).
//
// NadirView sampling (contract.md): pixel (column j, row i) samples the model
// point x = X - W*G/2 + (j + 0.5)*G, y = Y + H*G/2 - (i + 0.5)*G, looking
// down along -Z. Pixel centres are at integer pixel coordinates (the top-left
// pixel's centre is (0, 0)).

#include <Eigen/Core>
#include <string>
#include <vector>

#include "core/camera.h"
#include "core/json_io.h"
#include "core/transforms.h"

namespace geoalign {

struct NadirView {
  Eigen::Vector2d center = Eigen::Vector2d::Zero();  // (X, Y), model units
  double gsd = 1.0;                                  // G, model units per pixel
  int width = 0;                                     // W
  int height = 0;                                    // H

  static constexpr int kMaxSize = 32768;  // per side
  // gsd > 0 and finite, 1 <= width, height <= kMaxSize, finite centre.
  bool IsValid(std::string* error) const;

  // Model (x, y) of pixel (j, i) (fractional allowed).
  Eigen::Vector2d ModelFromPixel(const Eigen::Vector2d& pixel) const;
  Eigen::Vector2d PixelFromModel(const Eigen::Vector2d& xy) const;
  // [[G, 0, X - W*G/2 + G/2], [0, -G, Y + H*G/2 - G/2]].
  Eigen::Matrix<double, 2, 3> ModelFromPixelMatrix() const;
  // The model-frame edges of the image.
  double MinX() const { return center.x() - 0.5 * width * gsd; }
  double MaxX() const { return center.x() + 0.5 * width * gsd; }
  double MinY() const { return center.y() - 0.5 * height * gsd; }
  double MaxY() const { return center.y() + 0.5 * height * gsd; }
};

// nadir.json: {"center", "gsd", "width", "height", "model_from_pixel",
// "frame", "source"}.
Json JsonFromNadirView(const NadirView& view, const std::string& frame = "model",
                       const std::string& source = "");
// Throws Error(kBadInput) naming `what` (e.g. the file) when fields are
// missing or wrong.
NadirView NadirViewFromJson(const Json& json, const std::string& what);
void WriteNadirViewJson(const std::string& path, const NadirView& view, const std::string& frame,
                        const std::string& source);
NadirView ReadNadirViewJson(const std::string& path);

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
