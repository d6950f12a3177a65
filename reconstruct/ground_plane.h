#pragma once
// The ground plane of a reconstruction and the levelled frame.
//
// RANSAC plane fits (PCL) over the model's 3D points, with the inlier
// threshold taken from the scene's own scale (SfM units are arbitrary). Planes
// are tried largest first; a plane is the ground when the cameras are on its
// positive side and look down at it; a wall (normal across the viewing
// direction) or a roof (a large share of points below it) is rejected and the
// search goes on without its points. The chosen plane is refined by least
// squares on its inliers.

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/json_io.h"
#include "core/transforms.h"

namespace geoalign {

struct GroundPlaneOptions {
  // Inlier threshold as a fraction of the scene scale (the median distance
  // from a point to the nearest camera centre).
  double threshold_fraction = 0.02;
  // A plane must hold at least this share of the points to be considered.
  double min_inlier_fraction = 0.10;
  // How many planes to try before giving up.
  int max_planes = 6;
  int ransac_iterations = 2000;
  // Share of cameras that must be on the positive side.
  double min_cameras_above_fraction = 0.9;
  // Cameras must look at the plane within this angle of its anti-normal
  // (mean optical axis); walls are near 90 degrees.
  double max_view_angle_deg = 60.0;
  // A plane with more than this share of all points further than
  // `below_margin` thresholds under it is a roof or a raised platform.
  double max_below_fraction = 0.15;
  double below_margin = 3.0;
  // Least-squares refinement passes on the inliers.
  int refine_iterations = 3;

  bool IsValid(std::string* error) const;
};

// One candidate the search looked at (for the report).
struct PlaneCandidate {
  Eigen::Vector4d plane = Eigen::Vector4d::Zero();  // n.x + d = 0, |n| = 1, cameras positive
  int num_inliers = 0;
  double cameras_above_fraction = 0.0;
  double view_angle_deg = 0.0;
  double below_fraction = 0.0;
  bool accepted = false;
  std::string reason;  // why rejected
};

struct GroundPlaneReport {
  bool success = false;
  std::string reason;  // why not found
  // n.x + d = 0 in the model frame, |n| = 1, oriented towards the cameras.
  Eigen::Vector4d plane = Eigen::Vector4d::Zero();
  int num_points = 0;
  int num_inliers = 0;
  double scene_scale = 0.0;   // model units
  double threshold = 0.0;     // model units
  double rms_residual = 0.0;  // of the inliers, model units
  std::vector<char> inlier_mask;
  std::vector<PlaneCandidate> candidates;
  // Normal to +Z, ground at Z = 0, inlier centroid at X = Y = 0, scale 1.
  Sim3 leveled_from_model;
};

// `camera_centers` and `camera_axes` (unit optical axes, +z of each camera,
// in the model frame) may be of equal length or `camera_axes` empty.
GroundPlaneReport FitGroundPlane(const std::vector<Eigen::Vector3d>& points,
                                 const std::vector<Eigen::Vector3d>& camera_centers,
                                 const std::vector<Eigen::Vector3d>& camera_axes,
                                 const GroundPlaneOptions& options = {});

// leveled_from_model for a plane n.x + d = 0 (|n| = 1): the smallest rotation
// taking n to +Z, then the translation putting `origin_on_plane` (projected on
// the plane) at the origin.
Sim3 LeveledFromPlane(const Eigen::Vector4d& plane, const Eigen::Vector3d& origin_on_plane);

// Least-squares plane (smallest principal axis); nullopt for < 3 points.
std::optional<Eigen::Vector4d> FitPlaneLeastSquares(const std::vector<Eigen::Vector3d>& points);

// The inliers (indices into `points`) of the best RANSAC plane (PCL) with
// distance threshold `threshold`; empty when PCL finds none with at least
// `min_inliers` of them.
std::vector<int> RansacPlaneInliers(const std::vector<Eigen::Vector3d>& points, double threshold,
                                    int iterations, int min_inliers);

// level.json content (docs/workspace.md).
Json JsonFromGroundPlaneReport(const GroundPlaneReport& report, const GroundPlaneOptions& options);

}  // namespace geoalign
