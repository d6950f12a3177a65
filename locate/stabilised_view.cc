#include "locate/stabilised_view.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <opencv2/imgproc.hpp>

#include "core/gimbal.h"

namespace geoalign {

Eigen::Matrix3d ViewFromCam(double tilt_deg, double roll_deg) {
  // The real camera and the virtual nadir one at the same yaw, both from
  // DJI's angles (core/gimbal.h); the yaw cancels.
  return EnuFromCamera(GimbalAngles{0.0, -90.0, 0.0}).transpose() *
         EnuFromCamera(GimbalAngles{0.0, tilt_deg - 90.0, roll_deg});
}

double ViewTextureStd(const StabilisedView& view) {
  if (view.image.empty()) return 0.0;
  const cv::Mat rgb(view.image.height, view.image.width, CV_8UC(view.image.channels),
                    const_cast<uint8_t*>(view.image.data.data()));
  cv::Mat grey = rgb;
  if (view.image.channels == 3) cv::cvtColor(rgb, grey, cv::COLOR_RGB2GRAY);
  if (view.image.channels == 4) cv::cvtColor(rgb, grey, cv::COLOR_RGBA2GRAY);
  cv::Mat mask;
  if (!view.mask.empty()) {
    mask = cv::Mat(view.mask.height, view.mask.width, CV_8UC1,
                   const_cast<uint8_t*>(view.mask.data.data()));
  }
  cv::Scalar mean, stddev;
  cv::meanStdDev(grey, mean, stddev, mask);
  return stddev[0];
}

Eigen::Vector2d CamNormalisedFromView(const StabilisedView& view, const Eigen::Vector2d& view_px) {
  const Eigen::Vector3d ray_view((view_px.x() - view.principal_px.x()) / view.focal_px,
                                 (view_px.y() - view.principal_px.y()) / view.focal_px, 1.0);
  const Eigen::Vector3d ray_cam = view.view_from_cam.transpose() * ray_view;
  return ray_cam.head<2>() / ray_cam.z();
}

StabilisedView MakeStabilisedView(const ImageU8& photo, const Camera& camera, double tilt_deg,
                                  double roll_deg, int max_px) {
  if (photo.empty() || photo.channels != 3)
    throw std::invalid_argument("MakeStabilisedView: an RGB photo is needed");
  if (camera.width != photo.width || camera.height != photo.height)
    throw std::invalid_argument("MakeStabilisedView: the camera is not the photo's size");
  const double k = std::min(1.0, static_cast<double>(max_px) / std::max(photo.width, photo.height));
  const int w = std::max(1, static_cast<int>(std::lround(photo.width * k)));
  const int h = std::max(1, static_cast<int>(std::lround(photo.height * k)));
  StabilisedView view;
  view.focal_px = 0.5 * (camera.FocalX() + camera.FocalY()) * k;
  view.principal_px = Eigen::Vector2d(0.5 * w - 0.5, 0.5 * h - 0.5);
  view.view_from_cam = ViewFromCam(tilt_deg, roll_deg);

  // The remap: each view pixel's ray, in the real camera, through the lens
  // model, to photo pixels.
  cv::Mat map_x(h, w, CV_32F), map_y(h, w, CV_32F);
  const Eigen::Matrix3d cam_from_view = view.view_from_cam.transpose();
  for (int y = 0; y < h; ++y) {
    auto* mx = map_x.ptr<float>(y);
    auto* my = map_y.ptr<float>(y);
    for (int x = 0; x < w; ++x) {
      const Eigen::Vector3d ray_view((x - view.principal_px.x()) / view.focal_px,
                                     (y - view.principal_px.y()) / view.focal_px, 1.0);
      const Eigen::Vector2d colmap = ImgFromCam(camera, cam_from_view * ray_view);
      const bool finite = std::isfinite(colmap.x()) && std::isfinite(colmap.y());
      const Eigen::Vector2d px = finite ? PixelFromColmap(colmap) : Eigen::Vector2d(-1e6, -1e6);
      mx[x] = static_cast<float>(px.x());
      my[x] = static_cast<float>(px.y());
    }
  }
  const cv::Mat src(photo.height, photo.width, CV_8UC3, const_cast<uint8_t*>(photo.data.data()));
  view.image = ImageU8(w, h, 3);
  view.mask = ImageU8(w, h, 1);
  cv::Mat dst(h, w, CV_8UC3, view.image.data.data());
  cv::Mat dst_mask(h, w, CV_8UC1, view.mask.data.data());
  // Downsampling by k: blur first so the remap does not alias.
  cv::Mat smoothed = src;
  if (k < 0.75) cv::GaussianBlur(src, smoothed, cv::Size(), 0.5 / k);
  cv::remap(smoothed, dst, map_x, map_y, cv::INTER_LINEAR, cv::BORDER_CONSTANT,
            cv::Scalar(0, 0, 0));
  const cv::Mat ones(photo.height, photo.width, CV_8UC1, cv::Scalar(255));
  cv::remap(ones, dst_mask, map_x, map_y, cv::INTER_NEAREST, cv::BORDER_CONSTANT, cv::Scalar(0));
  return view;
}

}  // namespace geoalign
