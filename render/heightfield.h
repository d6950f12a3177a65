#pragma once
// A 2.5D surface from levelled points (+Z up): a height field on a regular
// grid, robust per-cell height (a percentile of the cell's points), local
// outliers removed, holes filled from their neighbours up to a distance;
// cells farther from data stay empty (no surface there, alpha 0 in a true
// orthophoto).

#include <cstdint>
#include <string>
#include <vector>

#include "core/scene.h"
#include "render/view.h"

namespace geoalign {

struct HeightField {
  double origin_x = 0;  // model x of the centre of cell (0, 0)
  double origin_y = 0;  // model y of the centre of cell (0, 0); rows go towards +y
  double cell = 1;      // model units
  int cols = 0;
  int rows = 0;
  std::vector<float> z;        // rows * cols
  std::vector<uint8_t> valid;  // 1 where the surface exists
  size_t Index(int c, int r) const { return static_cast<size_t>(r) * cols + c; }
};

struct HeightFieldOptions {
  double cell_size = 0;           // model units; 0 = the view's gsd (coarsened, see below)
  int max_cells_per_side = 1024;  // the cell grows until the grid fits
  double percentile = 0.5;        // per-cell height: 0.5 = median, higher favours roofs/canopy
  int outlier_window = 2;         // local median over (2w+1)^2 cells
  double outlier_mads = 5.0;      // removed when |z - local median| > this x 1.4826 x global MAD
  int max_fill_cells = 48;        // holes filled up to this many cells from data
  bool IsValid(std::string* error) const;
};

struct HeightFieldReport {
  int64_t num_points_used = 0;
  int64_t num_cells_with_points = 0;
  int64_t num_outlier_cells = 0;
  int64_t num_filled_cells = 0;
  int64_t num_empty_cells = 0;
};

// Covers `view` (plus a margin of a few cells). Points are world = origin + p.
HeightField BuildHeightField(const PointCloud& points, const NadirView& view,
                             const HeightFieldOptions& options,
                             HeightFieldReport* report = nullptr);

// Two triangles per cell whose four corners are valid (vertex = cell centre).
TriangleMesh MeshFromHeightField(const HeightField& field);

}  // namespace geoalign
