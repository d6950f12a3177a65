#include "render/points_to_splats.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <stdexcept>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <nanoflann.hpp>

#include "core/parallel.h"
#include "core/timer.h"

namespace geoalign {
namespace {

constexpr int kMaxNeighbors = 32;
constexpr float kShC0 = 0.28209479177387814f;

struct CloudAdaptor {
  const std::vector<Eigen::Vector3d>* points;
  size_t kdtree_get_point_count() const { return points->size(); }
  double kdtree_get_pt(size_t i, size_t dim) const { return (*points)[i][dim]; }
  template <class Box>
  bool kdtree_get_bbox(Box&) const {
    return false;
  }
};

using KdTree =
    nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<double, CloudAdaptor>,
                                        CloudAdaptor, 3, size_t>;

struct LocalShape {
  float sigma = 0;  // tangent sigma before capping
  bool planar = false;
  Eigen::Quaternionf rotation = Eigen::Quaternionf::Identity();
};

// Each position's shape from its k nearest neighbours.
std::vector<LocalShape> LocalShapes(const std::vector<Eigen::Vector3d>& pts,
                                    const PointSplatOptions& options) {
  const size_t n = pts.size();
  CloudAdaptor adaptor{&pts};
  KdTree tree(3, adaptor, nanoflann::KDTreeSingleIndexAdaptorParams(16));
  const int k = static_cast<int>(std::min<size_t>(options.num_neighbors, n - 1));
  std::vector<LocalShape> shapes(n);
  ParallelFor(
      0, static_cast<int64_t>(n),
      [&](int64_t i, int) {
        LocalShape& sh = shapes[i];
        if (k == 0) return;
        std::array<size_t, kMaxNeighbors + 1> idx;
        std::array<double, kMaxNeighbors + 1> d2;
        const Eigen::Vector3d& p = pts[i];
        const size_t found = tree.knnSearch(p.data(), k + 1, idx.data(), d2.data());
        double sum = 0;
        int count = 0;
        Eigen::Vector3d mean = Eigen::Vector3d::Zero();
        for (size_t j = 0; j < found; ++j) mean += pts[idx[j]];
        mean /= static_cast<double>(std::max<size_t>(1, found));
        Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
        for (size_t j = 0; j < found; ++j) {
          const Eigen::Vector3d d = pts[idx[j]] - mean;
          cov += d * d.transpose();
          if (idx[j] == static_cast<size_t>(i)) continue;
          sum += std::sqrt(d2[j]);
          ++count;
        }
        if (count == 0) return;
        sh.sigma = static_cast<float>(options.scale_factor * sum / count);
        if (!options.flatten || found < 4) return;
        Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig;
        eig.computeDirect(cov);
        const Eigen::Vector3d ev = eig.eigenvalues();  // ascending
        if (!(ev[1] > 0) || ev[0] > options.planarity * ev[1]) return;
        // Local axes: the two tangents, then the normal.
        Eigen::Matrix3d axes;
        axes.col(0) = eig.eigenvectors().col(2);
        axes.col(1) = eig.eigenvectors().col(1);
        axes.col(2) = axes.col(0).cross(axes.col(1)).normalized();
        sh.planar = true;
        sh.rotation = Eigen::Quaternionf(Eigen::Quaterniond(axes).normalized().cast<float>());
      },
      options.num_threads, 256);

  return shapes;
}

// The distinct positions and each point's index among them; both empty when
// every position is distinct (the usual cloud).
std::vector<Eigen::Vector3d> DistinctPositions(const std::vector<Eigen::Vector3d>& positions,
                                               std::vector<uint32_t>* distinct_of) {
  distinct_of->clear();
  std::vector<uint32_t> order(positions.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = static_cast<uint32_t>(i);
  auto key = [&](uint32_t i) {  // the bits: a strict order even for NaN
    std::array<uint64_t, 3> bits;
    std::memcpy(bits.data(), positions[i].data(), sizeof(bits));
    return bits;
  };
  std::sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) { return key(a) < key(b); });
  bool any = false;
  for (size_t k = 1; k < order.size() && !any; ++k) any = key(order[k]) == key(order[k - 1]);
  if (!any) return {};
  std::vector<Eigen::Vector3d> distinct;
  distinct_of->resize(positions.size());
  for (size_t k = 0; k < order.size(); ++k) {
    if (k == 0 || key(order[k]) != key(order[k - 1])) distinct.push_back(positions[order[k]]);
    (*distinct_of)[order[k]] = static_cast<uint32_t>(distinct.size() - 1);
  }
  return distinct;
}

}  // namespace

bool PointSplatOptions::IsValid(std::string* error) const {
  if (num_neighbors < 1 || num_neighbors > kMaxNeighbors) {
    return *error = "num_neighbors must be 1..32", false;
  }
  if (!(scale_factor > 0)) return *error = "scale_factor must be > 0", false;
  if (!(max_scale_ratio >= 1)) return *error = "max_scale_ratio must be >= 1", false;
  if (!(min_scale >= 0)) return *error = "min_scale must be >= 0", false;
  if (!(planarity >= 0 && planarity <= 1)) return *error = "planarity must be 0..1", false;
  if (!(flatten_ratio > 0 && flatten_ratio <= 1))
    return *error = "flatten_ratio must be in (0, 1]", false;
  if (!(opacity > 0 && opacity < 1)) return *error = "opacity must be in (0, 1)", false;
  return true;
}

GaussianSplats SplatsFromPoints(const PointCloud& cloud, const PointSplatOptions& options,
                                PointSplatReport* report) {
  const Stopwatch watch;
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument("SplatsFromPoints: " + error);
  const size_t n = cloud.size();
  if (!cloud.colors.empty() && cloud.colors.size() != n) {
    throw std::invalid_argument("SplatsFromPoints: colours do not match the points");
  }
  GaussianSplats s;
  s.origin = cloud.origin;
  s.sh_degree = 0;
  PointSplatReport rep;
  rep.num_points = n;
  if (n == 0) {
    if (report) *report = rep;
    return s;
  }

  // Neighbourhoods of the distinct positions: many points at one position
  // (a degenerate cloud) leave the k-d tree a leaf it cannot split, which
  // every query would then scan (minutes for 200 000 points at one place).
  std::vector<uint32_t> distinct_of;
  const std::vector<Eigen::Vector3d> distinct = DistinctPositions(cloud.positions, &distinct_of);
  std::vector<LocalShape> shapes =
      LocalShapes(distinct_of.empty() ? cloud.positions : distinct, options);
  if (!distinct_of.empty()) {
    std::vector<LocalShape> per_point(n);
    for (size_t i = 0; i < n; ++i) per_point[i] = shapes[distinct_of[i]];
    shapes.swap(per_point);
  }

  std::vector<float> sigmas;
  sigmas.reserve(n);
  for (const auto& sh : shapes) {
    if (sh.sigma > 0) sigmas.push_back(sh.sigma);
  }
  double median = options.min_scale > 0 ? options.min_scale : 1.0;
  if (!sigmas.empty()) {
    std::nth_element(sigmas.begin(), sigmas.begin() + sigmas.size() / 2, sigmas.end());
    median = sigmas[sigmas.size() / 2];
  }
  rep.median_sigma = median;
  const double cap = std::max(options.min_scale, options.max_scale_ratio * median);
  const float logit = std::log(options.opacity / (1.0f - options.opacity));

  // Positions go into float: recentre them on a rounded mean (kept in origin).
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : cloud.positions) mean += p / static_cast<double>(n);
  const Eigen::Vector3d shift = mean.array().round().matrix();
  s.origin = cloud.origin + shift;
  s.positions.resize(3 * n);
  s.sh.resize(3 * n);
  s.opacity_logit.assign(n, logit);
  s.log_scales.resize(3 * n);
  s.rotations.resize(4 * n);
  for (size_t i = 0; i < n; ++i) {
    const LocalShape& sh = shapes[i];
    double sigma = sh.sigma > 0 ? sh.sigma : median;  // a lone point: the typical size
    if (sigma > cap) {
      sigma = cap;
      ++rep.num_capped;
    }
    sigma = std::max(sigma, options.min_scale);
    sigma = std::max(sigma, 1e-9);
    for (int c = 0; c < 3; ++c)
      s.positions[3 * i + c] = static_cast<float>(cloud.positions[i][c] - shift[c]);
    Eigen::Vector3f rgb = options.default_color;
    if (!cloud.colors.empty()) rgb = cloud.colors[i].cast<float>() / 255.0f;
    for (int c = 0; c < 3; ++c) s.sh[3 * i + c] = (rgb[c] - 0.5f) / kShC0;
    const float ls = static_cast<float>(std::log(sigma));
    s.log_scales[3 * i + 0] = ls;
    s.log_scales[3 * i + 1] = ls;
    s.log_scales[3 * i + 2] =
        sh.planar ? static_cast<float>(std::log(sigma * options.flatten_ratio)) : ls;
    if (sh.planar) ++rep.num_flattened;
    s.rotations[4 * i + 0] = sh.rotation.w();
    s.rotations[4 * i + 1] = sh.rotation.x();
    s.rotations[4 * i + 2] = sh.rotation.y();
    s.rotations[4 * i + 3] = sh.rotation.z();
  }
  rep.time_s = watch.Seconds();
  if (report) *report = rep;
  return s;
}

}  // namespace geoalign
