// RefineByResection (locate/pose.h): the camera pose from 3D ground points.
#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include <Eigen/Eigenvalues>
#include <opencv2/calib3d.hpp>

#include "core/transforms.h"
#include "georef/geodesy.h"
#include "locate/pose.h"

namespace geoalign {
namespace {

struct ResectionInput {
  std::vector<cv::Point3d> ground_enu;  // metres, ENU at the ground fix
  std::vector<cv::Point2d> ray_cam;     // normalised image plane of the real camera
};

ResectionInput LiftInliers(const StabilisedView& view, const GeoRaster& satellite,
                           const DemRaster* dem, const LocalEnu& enu, double ground_h,
                           const RegistrationReport& reg) {
  ResectionInput in;
  for (const Correspondence& c : reg.inliers) {
    const LatLon ll = satellite.Wgs84FromPixel(c.satellite);
    double h = ground_h;
    if (dem) {
      const std::optional<double> at = dem->EllipsoidalHeightAt(ll.lat, ll.lon);
      if (!at) continue;
      h = *at;
    }
    const Eigen::Vector3d p = enu.EnuFromWgs84(ll.lat, ll.lon, h);
    const Eigen::Vector2d r = CamNormalisedFromView(view, c.query);
    in.ground_enu.emplace_back(p.x(), p.y(), p.z());
    in.ray_cam.emplace_back(r.x(), r.y());
  }
  return in;
}

// Camera centre (ENU) of a pose.
Eigen::Vector3d CentreOf(const cv::Mat& rvec, const cv::Mat& tvec) {
  cv::Mat r;
  cv::Rodrigues(rvec, r);
  const cv::Mat c = -r.t() * tvec;
  return Eigen::Vector3d(c.at<double>(0), c.at<double>(1), c.at<double>(2));
}

// Covariance of the camera centre's horizontal position: sigma^2 (J^T J)^-1
// of the reprojection, propagated to the centre by finite differences.
Eigen::Matrix2d CentreCovarianceXY(const ResectionInput& in, const std::vector<int>& inliers,
                                   const cv::Mat& rvec, const cv::Mat& tvec, double* rms) {
  std::vector<cv::Point3d> obj;
  std::vector<cv::Point2d> img;
  for (int i : inliers) obj.push_back(in.ground_enu[i]), img.push_back(in.ray_cam[i]);
  std::vector<cv::Point2d> proj;
  cv::Mat jac;
  cv::projectPoints(obj, rvec, tvec, cv::Mat::eye(3, 3, CV_64F), cv::Mat(), proj, jac);
  double ss = 0;
  for (size_t i = 0; i < img.size(); ++i) {
    const cv::Point2d d = proj[i] - img[i];
    ss += d.dot(d);
  }
  const int dof = std::max(1, static_cast<int>(2 * img.size()) - 6);
  *rms = std::sqrt(ss / (2.0 * img.size()));
  Eigen::Matrix<double, Eigen::Dynamic, 6> j(jac.rows, 6);
  for (int r = 0; r < jac.rows; ++r)
    for (int k = 0; k < 6; ++k) j(r, k) = jac.at<double>(r, k);
  const Eigen::Matrix<double, 6, 6> cov_params = (ss / dof) * (j.transpose() * j).inverse();
  Eigen::Matrix<double, 3, 6> dc;
  const Eigen::Vector3d c0 = CentreOf(rvec, tvec);
  for (int k = 0; k < 6; ++k) {
    cv::Mat rv = rvec.clone(), tv = tvec.clone();
    const double step = k < 3 ? 1e-6 : 1e-4;
    (k < 3 ? rv.at<double>(k) : tv.at<double>(k - 3)) += step;
    dc.col(k) = (CentreOf(rv, tv) - c0) / step;
  }
  return (dc * cov_params * dc.transpose()).topLeftCorner<2, 2>();
}

// Yaw (image up on the ground), DJI pitch and roll of a camera (ENU).
void AttitudeOf(const Eigen::Matrix3d& enu_from_cam, double* yaw, double* pitch, double* roll) {
  const Eigen::Vector3d up_img = -enu_from_cam.col(1), axis = enu_from_cam.col(2);
  const double psi = std::atan2(up_img.x(), up_img.y());
  const Eigen::Vector3d forward(std::sin(psi), std::cos(psi), 0),
      right(std::cos(psi), -std::sin(psi), 0);
  *yaw = WrapDegrees360(DegFromRad(psi));
  *pitch = DegFromRad(std::atan2(axis.dot(forward), -axis.z())) - 90.0;
  *roll = DegFromRad(std::asin(std::clamp(axis.dot(right), -1.0, 1.0)));
}

}  // namespace

bool RefineByResection(const StabilisedView& view, const GeoRaster& satellite, const DemRaster* dem,
                       const LocateOptions& options, LocatedPhoto* out) {
  if (!out->ground_height_m || !out->height_above_ground_m) return false;
  const LocalEnu enu(out->lat, out->lon, *out->ground_height_m);
  const ResectionInput in =
      LiftInliers(view, satellite, dem, enu, *out->ground_height_m, out->registration);
  const int n = static_cast<int>(in.ground_enu.size());
  if (n < options.min_resection_points) return false;

  // The ground fix as the starting pose: straight down, the registered yaw.
  const Eigen::Matrix3d view_from_enu_rot = [&] {
    const double psi = RadFromDeg(out->yaw_deg);
    Eigen::Matrix3d enu_from_view;
    enu_from_view.col(0) = Eigen::Vector3d(std::cos(psi), -std::sin(psi), 0);
    enu_from_view.col(1) = Eigen::Vector3d(-std::sin(psi), -std::cos(psi), 0);
    enu_from_view.col(2) = Eigen::Vector3d(0, 0, -1);
    return Eigen::Matrix3d(enu_from_view.transpose());
  }();
  const Eigen::Matrix3d cam_from_enu = view.view_from_cam.transpose() * view_from_enu_rot;
  const Eigen::Vector3d centre0(0, 0, *out->height_above_ground_m);
  cv::Mat r0(3, 3, CV_64F), rvec, tvec(3, 1, CV_64F);
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) r0.at<double>(a, b) = cam_from_enu(a, b);
  cv::Rodrigues(r0, rvec);
  const Eigen::Vector3d t0 = -cam_from_enu * centre0;
  for (int a = 0; a < 3; ++a) tvec.at<double>(a) = t0(a);

  std::vector<int> inliers;
  const double threshold = options.resection_threshold_px / view.focal_px;
  if (!cv::solvePnPRansac(in.ground_enu, in.ray_cam, cv::Mat::eye(3, 3, CV_64F), cv::Mat(), rvec,
                          tvec, true, 300, static_cast<float>(threshold), 0.999, inliers,
                          cv::SOLVEPNP_ITERATIVE))
    return false;
  if (static_cast<int>(inliers.size()) < options.min_resection_points) return false;
  std::vector<cv::Point3d> obj;
  std::vector<cv::Point2d> img;
  for (int i : inliers) obj.push_back(in.ground_enu[i]), img.push_back(in.ray_cam[i]);
  cv::solvePnPRefineLM(obj, img, cv::Mat::eye(3, 3, CV_64F), cv::Mat(), rvec, tvec);

  const Eigen::Vector3d centre = CentreOf(rvec, tvec);
  const double moved = centre.head<2>().norm();
  if (!std::isfinite(moved) || moved > options.max_resection_shift_ratio * centre0.z() + 1.0)
    return false;
  double rms = 0;
  const Eigen::Matrix2d cov = CentreCovarianceXY(in, inliers, rvec, tvec, &rms);
  const double sigma_xy = std::sqrt(
      std::max(0.0, Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(cov).eigenvalues().maxCoeff()));

  cv::Mat rmat;
  cv::Rodrigues(rvec, rmat);
  Eigen::Matrix3d enu_from_cam;
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) enu_from_cam(a, b) = rmat.at<double>(b, a);
  const Eigen::Vector3d llh = enu.Wgs84FromEnu(centre);
  out->lat = llh.x();
  out->lon = llh.y();
  out->alt_m = llh.z();
  out->height_above_ground_m = centre.z();
  AttitudeOf(enu_from_cam, &out->yaw_deg, &out->pitch_deg, &out->roll_deg);
  out->pose_method = "resection";
  out->resection_inliers = static_cast<int>(inliers.size());
  out->resection_rms_px = rms * view.focal_px;
  std::string reg_how;
  const double reg_sigma_m = RegistrationSigmaM(out->registration, out->satellite_gsd_m, &reg_how);
  const double raster_sigma_m = options.satellite_sigma_px * out->satellite_gsd_m;
  out->sigma_m =
      std::sqrt(sigma_xy * sigma_xy + reg_sigma_m * reg_sigma_m + raster_sigma_m * raster_sigma_m);
  out->sigma_source =
      "resection covariance, largest horizontal axis (" + std::to_string(sigma_xy) + " m, " +
      std::to_string(inliers.size()) + " points, rms " + std::to_string(out->resection_rms_px) +
      " px) + " + reg_how + " x satellite gsd (" + std::to_string(reg_sigma_m) +
      " m) + the raster's own error (" + std::to_string(raster_sigma_m) + " m), in quadrature";
  return true;
}

}  // namespace geoalign
