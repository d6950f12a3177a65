#pragma once
// The nadir view: the orthographic, straight-down sampling of contract.md
// (`geoalign render`), shared by the renderers (render/), the ray caster's
// orthographic rays, georef/ and the pipeline; and its file, nadir.json
// (docs/workspace.md), with its one reader and writer.
//
// Sampling (contract.md): pixel (column j, row i) samples the model point
// x = X - W*G/2 + (j + 0.5)*G, y = Y + H*G/2 - (i + 0.5)*G, looking down
// along -Z. Pixel centres are at integer pixel coordinates (the top-left
// pixel's centre is (0, 0)); +X is the image's right, +Y its top.

#include <string>

#include <Eigen/Core>

#include "core/json_io.h"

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
// "frame", "source"}; `frame` names the model frame ("leveled" for a
// workspace render), `source` what was rendered (splats, points, mesh,
// true_ortho).
Json JsonFromNadirView(const NadirView& view, const std::string& frame = "model",
                       const std::string& source = "");
// Throws Error(kBadInput) naming `what` (e.g. the file) when fields are
// missing or wrong: `model_from_pixel` is required and must be the view's
// sampling (what the writer wrote). `frame` and `source` (when given) get the
// file's "frame" (default "model") and "source" (default "").
NadirView NadirViewFromJson(const Json& json, const std::string& what, std::string* frame = nullptr,
                            std::string* source = nullptr);
void WriteNadirViewJson(const std::string& path, const NadirView& view, const std::string& frame,
                        const std::string& source);
NadirView ReadNadirViewJson(const std::string& path, std::string* frame = nullptr,
                            std::string* source = nullptr);

// The image a render's JSON describes, its `image` block: {"bytes",
// "fnv1a64" (64-bit FNV-1a of the PNG's bytes, 16 hex digits)}. The PNG and the JSON are two files,
// each written atomically; a process killed between the two leaves a PNG of one render beside the
// JSON of another, which this block tells apart (docs/workspace.md).
Json NadirImageJson(const std::string& png_path);
// Whether `png_path` is the image `nadir_json` describes; true also when the
// JSON has no `image` block (written before it was recorded). `why` says
// what differs.
bool NadirImageMatches(const Json& nadir_json, const std::string& png_path, std::string* why);
// Throws BadInput naming the PNG when it is not the image of `json_path`.
void CheckNadirImageMatches(const std::string& json_path, const std::string& png_path);

}  // namespace geoalign
