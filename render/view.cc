#include "render/view.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "core/error.h"

namespace geoalign {

NadirView CompleteNadirView(const PartialNadirView& p, const Eigen::Vector2d& extent_min,
                            const Eigen::Vector2d& extent_max) {
  NadirView v;
  const bool need_extent = !p.has_center || p.gsd <= 0 || p.width <= 0 || p.height <= 0;
  Eigen::Vector2d lo = extent_min, hi = extent_max;
  if (need_extent) {
    if (!(lo.array() <= hi.array()).all() || !lo.allFinite() || !hi.allFinite()) {
      throw UsageError(
          "the source has no XY extent to cover; give --center, --gsd, --width and "
          "--height");
    }
    const Eigen::Vector2d margin = p.margin_fraction * (hi - lo);
    lo -= margin;
    hi += margin;
  }
  Eigen::Vector2d size = hi - lo;
  v.center = p.has_center ? p.center : 0.5 * (lo + hi);
  if (p.has_center && need_extent) {
    // Cover the extent around the given centre.
    size = 2.0 * (hi - v.center).cwiseMax(v.center - lo);
  }
  // A degenerate extent (one point, a line) still gets a small square.
  const double longest = std::max(size.x(), size.y());
  if (longest <= 0) size = Eigen::Vector2d(1.0, 1.0);
  size = size.cwiseMax(1e-9 * std::max(1.0, longest));

  v.gsd = p.gsd;
  if (v.gsd > 0 && p.width <= 0 && p.height <= 0) {
    const double long_px = std::max(size.x(), size.y()) / v.gsd;
    if (p.max_long_side > 0 && long_px > p.max_long_side) {
      v.gsd = std::max(size.x(), size.y()) / p.max_long_side;
    } else if (p.min_long_side > 0 && long_px < p.min_long_side) {
      v.gsd = std::max(size.x(), size.y()) / p.min_long_side;
    }
  }
  if (v.gsd <= 0) {
    if (p.width > 0 && p.height > 0) {
      v.gsd = std::max(size.x() / p.width, size.y() / p.height);
    } else if (p.width > 0) {
      v.gsd = size.x() / p.width;
    } else if (p.height > 0) {
      v.gsd = size.y() / p.height;
    } else {
      v.gsd = std::max(size.x(), size.y()) / std::max(1, p.default_long_side);
    }
  }
  auto pixels = [&](double extent) {
    const double n = std::ceil(extent / v.gsd - 1e-9);
    return static_cast<int>(std::clamp(n, 1.0, 1e9));
  };
  v.width = p.width > 0 ? p.width : pixels(size.x());
  v.height = p.height > 0 ? p.height : pixels(size.y());
  std::string error;
  if (!v.IsValid(&error)) throw UsageError("render view: " + error);
  return v;
}

bool XYExtent(const std::vector<Eigen::Vector3d>& positions, const Eigen::Vector3d& origin,
              double trim_fraction, Eigen::Vector2d* min, Eigen::Vector2d* max) {
  if (positions.empty()) return false;
  for (int axis = 0; axis < 2; ++axis) {
    if (trim_fraction <= 0) {
      double lo = positions[0][axis], hi = lo;
      for (const auto& p : positions) {
        lo = std::min(lo, p[axis]);
        hi = std::max(hi, p[axis]);
      }
      (*min)[axis] = lo + origin[axis];
      (*max)[axis] = hi + origin[axis];
      continue;
    }
    std::vector<double> v(positions.size());
    for (size_t i = 0; i < positions.size(); ++i) v[i] = positions[i][axis];
    const size_t k = std::min(v.size() - 1, static_cast<size_t>(trim_fraction * v.size()));
    std::nth_element(v.begin(), v.begin() + k, v.end());
    (*min)[axis] = v[k] + origin[axis];
    std::nth_element(v.begin(), v.end() - 1 - k, v.end());
    (*max)[axis] = v[v.size() - 1 - k] + origin[axis];
  }
  return true;
}

bool PinholeView::IsValid(std::string* error) const {
  if (!camera.IsValid(error)) return false;
  if (camera.width < 1 || camera.height < 1 || camera.width > 32768 || camera.height > 32768) {
    return *error = "camera width/height must be 1..32768", false;
  }
  const int n = CameraModelNumParams(camera.model);
  const bool single = camera.model == CameraModelId::kSimplePinhole ||
                      camera.model == CameraModelId::kSimpleRadial ||
                      camera.model == CameraModelId::kRadial;
  for (int k = single ? 3 : 4; k < n; ++k) {
    if (camera.params[k] != 0) {
      return *error = "the splat rasterizer needs an undistorted camera (" +
                      CameraModelName(camera.model) + " with non-zero distortion)",
             false;
    }
  }
  if (!(near > 0)) return *error = "near must be > 0", false;
  return true;
}

}  // namespace geoalign
