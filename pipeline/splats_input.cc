#include "pipeline/splats_input.h"

#include <algorithm>
#include <vector>

#include "core/error.h"
#include "core/format.h"
#include "core/ply_io.h"
#include "georef/apply.h"

namespace geoalign {

namespace fs = std::filesystem;

std::string SplatsForWorkspace(const std::string& flag, const fs::path& workspace) {
  if (!flag.empty()) return flag;
  std::error_code ec;
  const fs::path p = workspace / "splats.ply";
  return fs::is_regular_file(p, ec) ? p.string() : std::string();
}

Json SplatFit::ToJson() const {
  return {{"inside_fraction", inside_fraction}, {"extent_ratio", extent_ratio}};
}

namespace {

// The p-th fraction of `v` (sorted in place).
double Percentile(std::vector<double>* v, double p) {
  if (v->empty()) return 0.0;
  const size_t k = std::min(v->size() - 1, static_cast<size_t>(p * static_cast<double>(v->size())));
  std::nth_element(v->begin(), v->begin() + static_cast<std::ptrdiff_t>(k), v->end());
  return (*v)[k];
}

struct Box2 {
  Eigen::Vector2d lo = Eigen::Vector2d::Zero(), hi = Eigen::Vector2d::Zero();
  double Diagonal() const { return (hi - lo).norm(); }
};

Box2 RobustBox(const std::vector<Eigen::Vector2d>& xy) {
  std::vector<double> xs, ys;
  xs.reserve(xy.size());
  ys.reserve(xy.size());
  for (const auto& p : xy) {
    xs.push_back(p.x());
    ys.push_back(p.y());
  }
  Box2 b;
  b.lo = {Percentile(&xs, 0.02), Percentile(&ys, 0.02)};
  b.hi = {Percentile(&xs, 0.98), Percentile(&ys, 0.98)};
  return b;
}

}  // namespace

SplatFit MeasureSplatFit(const GaussianSplats& s, const PointCloud& points) {
  // At most ~100k samples of each: the measure is statistical.
  const size_t s_step = std::max<size_t>(1, s.size() / 100000);
  const size_t p_step = std::max<size_t>(1, points.size() / 100000);
  std::vector<Eigen::Vector2d> splat_xy, point_xy;
  for (size_t i = 0; i < s.size(); i += s_step) {
    splat_xy.emplace_back(s.origin.x() + s.positions[3 * i], s.origin.y() + s.positions[3 * i + 1]);
  }
  for (size_t i = 0; i < points.size(); i += p_step) {
    point_xy.push_back((points.origin + points.positions[i]).head<2>());
  }
  SplatFit fit;
  if (splat_xy.empty() || point_xy.size() < 3) return fit;
  const Box2 pb = RobustBox(point_xy), sb = RobustBox(splat_xy);
  const Eigen::Vector2d grow = 0.25 * (pb.hi - pb.lo);
  const Eigen::Vector2d lo = pb.lo - grow, hi = pb.hi + grow;
  size_t inside = 0;
  for (const auto& p : splat_xy) {
    inside += (p.array() >= lo.array()).all() && (p.array() <= hi.array()).all();
  }
  fit.inside_fraction = static_cast<double>(inside) / static_cast<double>(splat_xy.size());
  fit.extent_ratio = pb.Diagonal() > 0 ? sb.Diagonal() / pb.Diagonal() : 0.0;
  return fit;
}

GaussianSplats LeveledSplatsFitting(const std::string& path, const LeveledWorkspace& workspace,
                                    SplatFit* fit_out) {
  GaussianSplats s = ReadSplatsPly(path);
  if (s.size() == 0) throw BadInput(path, "no splats");
  TransformSplats(workspace.leveled_from_model, &s);
  const SplatFit fit = MeasureSplatFit(s, workspace.points);
  if (fit_out) *fit_out = fit;
  if (fit.inside_fraction < 0.5 || !(fit.extent_ratio > 1.0 / 3 && fit.extent_ratio < 3.0)) {
    throw BadInput(path, "the splats do not fit the workspace's model (" +
                             FormatFixed(100 * fit.inside_fraction, 0) +
                             "% of them over its points, extent " +
                             FormatFixed(fit.extent_ratio, 2) +
                             " x the points'): splats of another model or frame? They must be "
                             "in the frame of WS/model");
  }
  return s;
}

}  // namespace geoalign
