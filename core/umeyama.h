#pragma once
// Closed-form least-squares similarity / rigid fits (Umeyama 1991, via Eigen).

#include <optional>
#include <vector>

#include <Eigen/Core>

#include "core/transforms.h"

namespace geoalign {

// dst_from_src minimising sum |dst_i - T * src_i|^2. With `estimate_scale`
// false the scale is fixed to 1. Returns nullopt for fewer than 3 points,
// mismatched sizes, or a degenerate (collinear) configuration.
std::optional<Sim3> EstimateSim3Umeyama(const std::vector<Eigen::Vector3d>& src,
                                        const std::vector<Eigen::Vector3d>& dst,
                                        bool estimate_scale = true);

// The 2D counterpart; needs 2 distinct points.
std::optional<Sim2> EstimateSim2Umeyama(const std::vector<Eigen::Vector2d>& src,
                                        const std::vector<Eigen::Vector2d>& dst,
                                        bool estimate_scale = true);

}  // namespace geoalign
