#include "render/heightfield.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "core/cancel.h"

namespace geoalign {

bool HeightFieldOptions::IsValid(std::string* error) const {
  if (!(cell_size >= 0)) return *error = "cell_size must be >= 0", false;
  if (max_cells_per_side < 2 || max_cells_per_side > 8192) {
    return *error = "max_cells_per_side must be 2..8192", false;
  }
  if (!(percentile >= 0 && percentile <= 1)) return *error = "percentile must be 0..1", false;
  if (outlier_window < 0 || outlier_window > 10)
    return *error = "outlier_window must be 0..10", false;
  if (!(outlier_mads > 0)) return *error = "outlier_mads must be > 0", false;
  if (max_fill_cells < 0) return *error = "max_fill_cells must be >= 0", false;
  return true;
}

namespace {

// The grid: the view plus `margin` cells on each side, the cell coarsened
// until the grid fits max_cells_per_side; z and valid left empty.
HeightField GridCovering(const NadirView& view, const HeightFieldOptions& options) {
  HeightField f;
  const double w = view.MaxX() - view.MinX(), h = view.MaxY() - view.MinY();
  f.cell = options.cell_size > 0 ? options.cell_size : view.gsd;
  const int margin = 2;
  f.cell = std::max(f.cell, std::max(w, h) / (options.max_cells_per_side - 2 * margin));
  f.cols = static_cast<int>(std::ceil(w / f.cell)) + 2 * margin;
  f.rows = static_cast<int>(std::ceil(h / f.cell)) + 2 * margin;
  f.origin_x = view.MinX() - (margin - 0.5) * f.cell;
  f.origin_y = view.MinY() - (margin - 0.5) * f.cell;
  return f;
}

// Step 1: each cell's height, the `percentile` of its points' heights (the
// points bucketed per cell by a counting sort, no per-cell vectors).
void CellHeights(const PointCloud& points, double percentile, HeightField* field,
                 HeightFieldReport* rep) {
  HeightField& f = *field;
  const size_t n = static_cast<size_t>(f.cols) * f.rows;
  std::vector<uint32_t> start(n + 1, 0);
  std::vector<uint32_t> cell_of(points.size(), UINT32_MAX);
  for (size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector3d p = points.origin + points.positions[i];
    const long c = std::lround((p.x() - f.origin_x) / f.cell);
    const long r = std::lround((p.y() - f.origin_y) / f.cell);
    if (c < 0 || r < 0 || c >= f.cols || r >= f.rows || !p.allFinite()) continue;
    cell_of[i] = static_cast<uint32_t>(f.Index(static_cast<int>(c), static_cast<int>(r)));
    ++start[cell_of[i] + 1];
    ++rep->num_points_used;
  }
  for (size_t k = 0; k < n; ++k) start[k + 1] += start[k];
  std::vector<float> zs(start[n]);
  {
    std::vector<uint32_t> cur(start.begin(), start.end() - 1);
    for (size_t i = 0; i < points.size(); ++i) {
      if (cell_of[i] == UINT32_MAX) continue;
      zs[cur[cell_of[i]]++] = static_cast<float>(points.origin.z() + points.positions[i].z());
    }
  }
  f.z.assign(n, 0.0f);
  f.valid.assign(n, 0);
  for (size_t k = 0; k < n; ++k) {
    const uint32_t a = start[k], b = start[k + 1];
    if (a == b) continue;
    const uint32_t m = a + static_cast<uint32_t>(std::lround(percentile * (b - a - 1)));
    std::nth_element(zs.begin() + a, zs.begin() + m, zs.begin() + b);
    f.z[k] = zs[m];
    f.valid[k] = 1;
    ++rep->num_cells_with_points;
  }
}

// Step 2: outliers, by deviation from the local median of the valid cells
// (window (2 win + 1)^2) beyond `mads` x 1.4826 x the median deviation.
void RemoveOutlierCells(int win, double mads, HeightField* field, HeightFieldReport* rep) {
  HeightField& f = *field;
  const size_t n = f.z.size();
  std::vector<float> dev(n, 0.0f);
  std::vector<float> local;
  std::vector<float> all_dev;
  for (int r = 0; r < f.rows; ++r) {
    ThrowIfInterrupted("the height field's outlier cells");
    for (int c = 0; c < f.cols; ++c) {
      const size_t k = f.Index(c, r);
      if (!f.valid[k]) continue;
      local.clear();
      for (int dr = -win; dr <= win; ++dr) {
        for (int dc = -win; dc <= win; ++dc) {
          const int rr = r + dr, cc = c + dc;
          if (rr < 0 || cc < 0 || rr >= f.rows || cc >= f.cols) continue;
          const size_t kk = f.Index(cc, rr);
          if (f.valid[kk]) local.push_back(f.z[kk]);
        }
      }
      if (local.size() < 3) continue;
      std::nth_element(local.begin(), local.begin() + local.size() / 2, local.end());
      dev[k] = f.z[k] - local[local.size() / 2];
      all_dev.push_back(std::abs(dev[k]));
    }
  }
  if (all_dev.empty()) return;
  std::nth_element(all_dev.begin(), all_dev.begin() + all_dev.size() / 2, all_dev.end());
  const double mad = all_dev[all_dev.size() / 2];
  const double thr = mads * 1.4826 * std::max(mad, 1e-6 * f.cell);
  for (size_t k = 0; k < n; ++k) {
    if (f.valid[k] && std::abs(dev[k]) > thr) {
      f.valid[k] = 0;
      ++rep->num_outlier_cells;
    }
  }
}

// Step 3: holes grow inwards, each pass filling the cells next to data with
// the mean of their valid 8-neighbours, up to `max_passes` passes.
void FillHoles(int max_passes, HeightField* field, HeightFieldReport* rep) {
  HeightField& f = *field;
  std::vector<uint8_t> next = f.valid;
  std::vector<float> next_z = f.z;
  for (int pass = 0; pass < max_passes; ++pass) {
    ThrowIfInterrupted("the height field's hole filling");
    bool changed = false;
    for (int r = 0; r < f.rows; ++r) {
      for (int c = 0; c < f.cols; ++c) {
        const size_t k = f.Index(c, r);
        if (f.valid[k]) continue;
        double sum = 0;
        int cnt = 0;
        for (int dr = -1; dr <= 1; ++dr) {
          for (int dc = -1; dc <= 1; ++dc) {
            const int rr = r + dr, cc = c + dc;
            if (rr < 0 || cc < 0 || rr >= f.rows || cc >= f.cols) continue;
            const size_t kk = f.Index(cc, rr);
            if (f.valid[kk]) {
              sum += f.z[kk];
              ++cnt;
            }
          }
        }
        if (cnt == 0) continue;
        next[k] = 1;
        next_z[k] = static_cast<float>(sum / cnt);
        ++rep->num_filled_cells;
        changed = true;
      }
    }
    f.valid = next;
    f.z = next_z;
    if (!changed) break;
  }
}

}  // namespace

HeightField BuildHeightField(const PointCloud& points, const NadirView& view,
                             const HeightFieldOptions& options, HeightFieldReport* report) {
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument("BuildHeightField: " + error);
  if (!view.IsValid(&error)) throw std::invalid_argument("BuildHeightField: " + error);
  HeightFieldReport rep;
  HeightField f = GridCovering(view, options);
  CellHeights(points, options.percentile, &f, &rep);
  if (rep.num_cells_with_points > 8) {
    RemoveOutlierCells(options.outlier_window, options.outlier_mads, &f, &rep);
  }
  FillHoles(options.max_fill_cells, &f, &rep);
  for (size_t k = 0; k < f.valid.size(); ++k) rep.num_empty_cells += !f.valid[k];
  if (report) *report = rep;
  return f;
}

TriangleMesh MeshFromHeightField(const HeightField& f) {
  TriangleMesh mesh;
  mesh.origin = Eigen::Vector3d(f.origin_x, f.origin_y, 0);
  std::vector<int> vid(f.z.size(), -1);
  for (int r = 0; r < f.rows; ++r) {
    for (int c = 0; c < f.cols; ++c) {
      const size_t k = f.Index(c, r);
      if (!f.valid[k]) continue;
      vid[k] = static_cast<int>(mesh.vertices.size());
      mesh.vertices.emplace_back(c * f.cell, r * f.cell, f.z[k]);
    }
  }
  for (int r = 0; r + 1 < f.rows; ++r) {
    for (int c = 0; c + 1 < f.cols; ++c) {
      const int a = vid[f.Index(c, r)], b = vid[f.Index(c + 1, r)];
      const int d = vid[f.Index(c, r + 1)], e = vid[f.Index(c + 1, r + 1)];
      if (a < 0 || b < 0 || d < 0 || e < 0) continue;
      mesh.faces.emplace_back(a, b, e);
      mesh.faces.emplace_back(a, e, d);
    }
  }
  return mesh;
}

}  // namespace geoalign
