#pragma once
// The project's own small scene types, shared by render/ (which draws them)
// and georef/ (which transforms them into a map frame) without either
// depending on the other, and filled by app/ from reconstruct/'s COLMAP model.
//
// Large coordinates never go into float: positions are stored relative to a
// double-precision `origin` (world = origin + position).

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/camera.h"
#include "core/transforms.h"

namespace geoalign {

// 3D Gaussian splats as in the reference implementation's PLY:
// x y z, f_dc_0..2, f_rest_*, opacity (logit), scale_0..2 (log), rot_0..3 (w x y z).
struct GaussianSplats {
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  int sh_degree = 0;  // 0..3; coefficients per channel = (sh_degree + 1)^2

  std::vector<float> positions;      // 3 per splat, relative to origin
  std::vector<float> sh;             // per splat: [coefficient k][channel c], k-major:
                                     //   sh[(i * K + k) * 3 + c], K = (deg+1)^2; k = 0 is f_dc
  std::vector<float> opacity_logit;  // 1 per splat
  std::vector<float> log_scales;     // 3 per splat
  std::vector<float> rotations;      // 4 per splat, w x y z (normalised on use)

  size_t size() const { return opacity_logit.size(); }
  int NumShCoefficients() const { return (sh_degree + 1) * (sh_degree + 1); }
};

// Coloured points (e.g. a COLMAP model's points, or a point PLY).
struct PointCloud {
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  std::vector<Eigen::Vector3d> positions;            // relative to origin
  std::vector<Eigen::Matrix<uint8_t, 3, 1>> colors;  // RGB; empty or one per point
  std::vector<Eigen::Vector3f> normals;              // empty or one per point
  std::vector<uint32_t> track_lengths;               // empty or one per point (COLMAP track length)
  size_t size() const { return positions.size(); }
};

// A triangle mesh with optional vertex colours.
struct TriangleMesh {
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  std::vector<Eigen::Vector3d> vertices;  // relative to origin
  std::vector<Eigen::Vector3i> faces;
  std::vector<Eigen::Matrix<uint8_t, 3, 1>> colors;  // empty or one per vertex
};

// A photo with its calibrated camera and pose in some world frame.
struct PosedImage {
  std::string name;  // file name as in the images folder
  std::string path;  // full path to the photo
  Camera camera;     // COLMAP model and parameters (COLMAP pixel convention)
  Rigid3 cam_from_world;
};

}  // namespace geoalign
