// One of the two files (with merge/merge.cc) that include PCL: its headers compile slowly.
#include "reconstruct/ground_plane.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Eigenvalues>
#include <pcl/PointIndices.h>
#include <pcl/console/print.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/sample_consensus/ransac.h>
#include <pcl/sample_consensus/sac_model_plane.h>

namespace geoalign {

bool GroundPlaneOptions::IsValid(std::string* error) const {
  if (!(threshold_fraction > 0 && threshold_fraction < 1)) {
    return *error = "ground threshold_fraction must be in (0, 1)", false;
  }
  if (!(min_inlier_fraction > 0 && min_inlier_fraction <= 1)) {
    return *error = "ground min_inlier_fraction must be in (0, 1]", false;
  }
  if (max_planes < 1) return *error = "ground max_planes must be >= 1", false;
  if (ransac_iterations < 10) return *error = "ground ransac_iterations must be >= 10", false;
  if (!(min_cameras_above_fraction >= 0 && min_cameras_above_fraction <= 1)) {
    return *error = "ground min_cameras_above_fraction must be in [0, 1]", false;
  }
  if (!(max_view_angle_deg > 0 && max_view_angle_deg <= 90)) {
    return *error = "ground max_view_angle_deg must be in (0, 90]", false;
  }
  if (!(max_below_fraction >= 0 && max_below_fraction <= 1)) {
    return *error = "ground max_below_fraction must be in [0, 1]", false;
  }
  if (refine_iterations < 0) return *error = "ground refine_iterations must be >= 0", false;
  return true;
}

std::optional<Eigen::Vector4d> FitPlaneLeastSquares(const std::vector<Eigen::Vector3d>& points) {
  if (points.size() < 3) return std::nullopt;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : points) mean += p;
  mean /= static_cast<double>(points.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto& p : points) cov += (p - mean) * (p - mean).transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
  if (eig.info() != Eigen::Success) return std::nullopt;
  // Degenerate when the two largest spreads do not span a plane.
  if (!(eig.eigenvalues()(1) > 1e-12 * std::max(1.0, eig.eigenvalues()(2)))) return std::nullopt;
  const Eigen::Vector3d n = eig.eigenvectors().col(0).normalized();
  return Eigen::Vector4d(n.x(), n.y(), n.z(), -n.dot(mean));
}

Sim3 LeveledFromPlane(const Eigen::Vector4d& plane, const Eigen::Vector3d& origin_on_plane) {
  const Eigen::Vector3d n = plane.head<3>().normalized();
  const double d = plane[3] / plane.head<3>().norm();
  const Eigen::Quaterniond leveled_r_model =
      Eigen::Quaterniond::FromTwoVectors(n, Eigen::Vector3d::UnitZ());
  // Project the origin onto the plane, then move it to (0, 0, 0).
  const Eigen::Vector3d on_plane = origin_on_plane - (n.dot(origin_on_plane) + d) * n;
  const Eigen::Vector3d t = -(leveled_r_model * on_plane);
  return Sim3(1.0, leveled_r_model, t);
}

namespace {

double Median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  const size_t mid = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + mid, v.end());
  return v[mid];
}

double SceneScale(const std::vector<Eigen::Vector3d>& points,
                  const std::vector<Eigen::Vector3d>& centers) {
  const size_t step = std::max<size_t>(1, points.size() / 20000);
  std::vector<double> d;
  for (size_t i = 0; i < points.size(); i += step) {
    double best = std::numeric_limits<double>::infinity();
    for (const auto& c : centers) best = std::min(best, (points[i] - c).squaredNorm());
    if (std::isfinite(best)) d.push_back(std::sqrt(best));
  }
  if (!d.empty()) return Median(d);
  // No cameras: the spread of the points.
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : points) mean += p;
  mean /= std::max<size_t>(1, points.size());
  for (const auto& p : points) d.push_back((p - mean).norm());
  return Median(d);
}

// The cameras' mean optical axis (unit), or nullopt when there are none.
std::optional<Eigen::Vector3d> MeanViewAxis(const std::vector<Eigen::Vector3d>& camera_axes) {
  Eigen::Vector3d mean_axis = Eigen::Vector3d::Zero();
  for (const auto& a : camera_axes) mean_axis += a.normalized();
  if (!(mean_axis.norm() > 1e-9)) return std::nullopt;
  mean_axis.normalize();
  return mean_axis;
}

// One RANSAC plane (PCL) over points[remaining]: the inliers as indices into
// `remaining`; false when PCL finds no plane with `min_inliers`. PCL's
// sample_consensus classes directly (what pcl::SACSegmentation runs for
// SACMODEL_PLANE / SAC_RANSAC without refitting): libpcl_segmentation would
// load libpcl_features, _filters and _ml with it, about 190,000 symbol
// relocations that every geoalign process paid at start-up.
bool RansacPlane(const std::vector<Eigen::Vector3d>& points, const std::vector<int>& remaining,
                 double threshold, int iterations, int min_inliers, pcl::PointIndices* inliers) {
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZ>);
  cloud->reserve(remaining.size());
  // Centre the coordinates: PCL works in float.
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  for (int i : remaining) center += points[i];
  center /= static_cast<double>(remaining.size());
  for (int i : remaining) {
    const Eigen::Vector3d p = points[i] - center;
    cloud->push_back(pcl::PointXYZ(static_cast<float>(p.x()), static_cast<float>(p.y()),
                                   static_cast<float>(p.z())));
  }
  inliers->indices.clear();
  const pcl::SampleConsensusModelPlane<pcl::PointXYZ>::Ptr model(
      new pcl::SampleConsensusModelPlane<pcl::PointXYZ>(cloud));
  pcl::RandomSampleConsensus<pcl::PointXYZ> ransac(model, threshold);
  ransac.setMaxIterations(iterations);
  if (!ransac.computeModel()) return false;
  Eigen::VectorXf coefficients;
  ransac.getInliers(inliers->indices);
  ransac.getModelCoefficients(coefficients);
  return coefficients.size() == 4 && static_cast<int>(inliers->indices.size()) >= min_inliers;
}

// A plane oriented towards the cameras, with the figures that decide
// whether it is the ground, and the decision.
PlaneCandidate JudgeCandidate(Eigen::Vector4d plane, int num_inliers,
                              const std::vector<Eigen::Vector3d>& points,
                              const std::vector<Eigen::Vector3d>& camera_centers,
                              const std::optional<Eigen::Vector3d>& mean_axis, double threshold,
                              const GroundPlaneOptions& options) {
  Eigen::Vector3d n = plane.head<3>();
  double d = plane[3];
  PlaneCandidate candidate;
  // Orient towards the cameras.
  double side = 0.0;
  for (const auto& c : camera_centers) side += n.dot(c) + d;
  if (side < 0) n = -n, d = -d;
  candidate.plane << n, d;
  candidate.num_inliers = num_inliers;
  int above = 0;
  for (const auto& c : camera_centers) above += n.dot(c) + d > threshold;
  candidate.cameras_above_fraction =
      camera_centers.empty() ? 1.0 : static_cast<double>(above) / camera_centers.size();
  candidate.view_angle_deg =
      mean_axis ? DegFromRad(std::acos(std::clamp(-mean_axis->dot(n), -1.0, 1.0))) : 0.0;
  int below = 0;
  for (const auto& p : points) below += n.dot(p) + d < -options.below_margin * threshold;
  candidate.below_fraction = static_cast<double>(below) / points.size();

  if (candidate.cameras_above_fraction < options.min_cameras_above_fraction) {
    candidate.reason = "cameras not above it";
  } else if (candidate.view_angle_deg > options.max_view_angle_deg) {
    candidate.reason = "cameras do not look down at it (a wall?)";
  } else if (candidate.below_fraction > options.max_below_fraction) {
    candidate.reason = "many points below it (a roof?)";
  } else {
    candidate.accepted = true;
  }
  return candidate;
}

// Drops the inliers (indices into `remaining`) from `remaining`.
void DropInliers(const pcl::PointIndices& inliers, std::vector<int>* remaining) {
  std::vector<char> drop(remaining->size(), 0);
  for (int k : inliers.indices) drop[k] = 1;
  std::vector<int> next;
  for (size_t k = 0; k < remaining->size(); ++k) {
    if (!drop[k]) next.push_back((*remaining)[k]);
  }
  remaining->swap(next);
}

// Planes largest first until one qualifies as the ground (each candidate
// appended to report->candidates); nullopt when none does.
std::optional<Eigen::Vector4d> SearchGroundPlane(const std::vector<Eigen::Vector3d>& points,
                                                 const std::vector<Eigen::Vector3d>& camera_centers,
                                                 const std::optional<Eigen::Vector3d>& mean_axis,
                                                 int min_inliers, const GroundPlaneOptions& options,
                                                 GroundPlaneReport* report) {
  const double threshold = report->threshold;
  // Points not yet explained by a rejected plane.
  std::vector<int> remaining(points.size());
  for (size_t i = 0; i < points.size(); ++i) remaining[i] = static_cast<int>(i);
  for (int attempt = 0; attempt < options.max_planes; ++attempt) {
    if (static_cast<int>(remaining.size()) < min_inliers) break;
    pcl::PointIndices inliers;
    if (!RansacPlane(points, remaining, threshold, options.ransac_iterations, min_inliers,
                     &inliers)) {
      break;
    }
    // Refit in double on the inliers (least squares), back in model coordinates.
    std::vector<Eigen::Vector3d> inlier_points;
    for (int k : inliers.indices) inlier_points.push_back(points[remaining[k]]);
    auto plane = FitPlaneLeastSquares(inlier_points);
    if (!plane) break;
    report->candidates.push_back(JudgeCandidate(*plane, static_cast<int>(inliers.indices.size()),
                                                points, camera_centers, mean_axis, threshold,
                                                options));
    if (report->candidates.back().accepted) return report->candidates.back().plane;
    // Drop this plane's inliers and look for the next plane.
    DropInliers(inliers, &remaining);
  }
  return std::nullopt;
}

// Refines `plane` on all its inliers (over every point) and fills the
// report's plane, residual, mask and levelling; false (with the reason)
// when the refinement loses the inliers.
bool RefineGroundPlane(const std::vector<Eigen::Vector3d>& points, Eigen::Vector4d plane,
                       const GroundPlaneOptions& options, GroundPlaneReport* report) {
  const double threshold = report->threshold;
  std::vector<char> mask(points.size(), 0);
  auto collect = [&](const Eigen::Vector4d& pl) {
    std::vector<Eigen::Vector3d> in;
    for (size_t i = 0; i < points.size(); ++i) {
      mask[i] = std::abs(pl.head<3>().dot(points[i]) + pl[3]) <= threshold;
      if (mask[i]) in.push_back(points[i]);
    }
    return in;
  };
  std::vector<Eigen::Vector3d> inlier_points = collect(plane);
  for (int it = 0; it < options.refine_iterations; ++it) {
    auto refit = FitPlaneLeastSquares(inlier_points);
    if (!refit) break;
    if (refit->head<3>().dot(plane.head<3>()) < 0) *refit = -*refit;
    plane = *refit;
    inlier_points = collect(plane);
  }
  double ss = 0.0;
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const auto& p : inlier_points) {
    const double r = plane.head<3>().dot(p) + plane[3];
    ss += r * r;
    centroid += p;
  }
  report->num_inliers = static_cast<int>(inlier_points.size());
  if (report->num_inliers < 3) {
    report->reason = "refinement lost the inliers";
    return false;
  }
  centroid /= static_cast<double>(inlier_points.size());
  report->rms_residual = std::sqrt(ss / inlier_points.size());
  report->plane = plane;
  report->inlier_mask = mask;
  report->leveled_from_model = LeveledFromPlane(plane, centroid);
  return true;
}

}  // namespace

std::vector<int> RansacPlaneInliers(const std::vector<Eigen::Vector3d>& points, double threshold,
                                    int iterations, int min_inliers) {
  std::vector<int> all(points.size());
  for (size_t i = 0; i < points.size(); ++i) all[i] = static_cast<int>(i);
  pcl::PointIndices inliers;
  if (points.size() < 3 ||
      !RansacPlane(points, all, threshold, iterations, min_inliers, &inliers)) {
    return {};
  }
  std::vector<int> out;
  out.reserve(inliers.indices.size());
  for (int k : inliers.indices) out.push_back(all[k]);
  return out;
}

GroundPlaneReport FitGroundPlane(const std::vector<Eigen::Vector3d>& points,
                                 const std::vector<Eigen::Vector3d>& camera_centers,
                                 const std::vector<Eigen::Vector3d>& camera_axes,
                                 const GroundPlaneOptions& options) {
  GroundPlaneReport report;
  report.num_points = static_cast<int>(points.size());
  std::string error;
  if (!options.IsValid(&error)) {
    report.reason = error;
    return report;
  }
  if (points.size() < 10) {
    report.reason = "only " + std::to_string(points.size()) + " 3D points";
    return report;
  }
  report.scene_scale = SceneScale(points, camera_centers);
  if (!(report.scene_scale > 0)) {
    report.reason = "degenerate point cloud (zero extent)";
    return report;
  }
  report.threshold = options.threshold_fraction * report.scene_scale;
  // Library code prints nothing (PCL reports degenerate samples on stderr).
  pcl::console::setVerbosityLevel(pcl::console::L_ALWAYS);
  const int min_inliers =
      std::max(3, static_cast<int>(std::ceil(options.min_inlier_fraction * points.size())));
  const std::optional<Eigen::Vector4d> chosen = SearchGroundPlane(
      points, camera_centers, MeanViewAxis(camera_axes), min_inliers, options, &report);
  if (!chosen) {
    report.reason = report.candidates.empty()
                        ? "no plane holds " + std::to_string(min_inliers) + " points"
                        : "no plane qualifies as the ground (" +
                              std::to_string(report.candidates.size()) + " tried)";
    return report;
  }
  report.success = RefineGroundPlane(points, *chosen, options, &report);
  return report;
}

Json JsonFromGroundPlaneReport(const GroundPlaneReport& report, const GroundPlaneOptions& options) {
  Json j;
  j["frame"] = "leveled_from_model";
  j["leveled_from_model"] = JsonFromMatrix(report.leveled_from_model.ToMatrix4());
  j["plane"] = {report.plane[0], report.plane[1], report.plane[2], report.plane[3]};
  j["num_points"] = report.num_points;
  j["num_inliers"] = report.num_inliers;
  j["threshold"] = report.threshold;
  j["scene_scale"] = report.scene_scale;
  j["rms_residual"] = report.rms_residual;
  j["rms_residual_fraction_of_scale"] =
      report.scene_scale > 0 ? report.rms_residual / report.scene_scale : 0.0;
  Json candidates = Json::array();
  for (const auto& c : report.candidates) {
    candidates.push_back({{"plane", {c.plane[0], c.plane[1], c.plane[2], c.plane[3]}},
                          {"num_inliers", c.num_inliers},
                          {"cameras_above_fraction", c.cameras_above_fraction},
                          {"view_angle_deg", c.view_angle_deg},
                          {"below_fraction", c.below_fraction},
                          {"accepted", c.accepted},
                          {"reason", c.reason}});
  }
  j["candidates"] = candidates;
  j["options"] = {{"threshold_fraction", options.threshold_fraction},
                  {"min_inlier_fraction", options.min_inlier_fraction},
                  {"max_planes", options.max_planes},
                  {"max_view_angle_deg", options.max_view_angle_deg},
                  {"max_below_fraction", options.max_below_fraction}};
  return j;
}

}  // namespace geoalign
