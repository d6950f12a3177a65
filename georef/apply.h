#pragma once
// Applying a similarity (e.g. crs_from_model, enu_from_model) to the scene
// types of core/scene.h. Positions stay relative to a double-precision
// origin: world_target = target_from_source * (origin + p) = new_origin + p'.

#include <optional>
#include <vector>

#include <Eigen/Core>

#include "core/scene.h"
#include "core/transforms.h"

namespace geoalign {

// The origin used when none is given: target_from_source * old origin,
// rounded to whole units (a tidy `comment offset` in PLYs).
Eigen::Vector3d DefaultTargetOrigin(const Sim3& target_from_source,
                                    const Eigen::Vector3d& source_origin);

// Positions (and normals, rotated) of points.
void TransformPointCloud(const Sim3& target_from_source, PointCloud* cloud,
                         const std::optional<Eigen::Vector3d>& new_origin = std::nullopt);
void TransformMesh(const Sim3& target_from_source, TriangleMesh* mesh,
                   const std::optional<Eigen::Vector3d>& new_origin = std::nullopt);

// cam_from_world becomes cam_from_target (rigid: the camera frame is rescaled
// by s, which leaves every projection unchanged); the camera centre C becomes
// target_from_source * C.
void TransformPosedImage(const Sim3& target_from_source, PosedImage* image);
void TransformPosedImages(const Sim3& target_from_source, std::vector<PosedImage>* images);
Eigen::Vector3d CameraCenter(const PosedImage& image);

// Splats: positions, rotations (q' = R q), log-scales (+ log s) and the
// spherical-harmonic coefficients of degrees 1-3 rotated by R
// (georef/sh_rotation.h), so view-dependent colour follows the rotation.
void TransformSplats(const Sim3& target_from_source, GaussianSplats* splats,
                     const std::optional<Eigen::Vector3d>& new_origin = std::nullopt);

}  // namespace geoalign
