#pragma once
// The stabilised nadir view of a photo: the photo resampled as a virtual
// camera at the same centre looking straight down, with the same heading
// (image top towards the photo's yaw), lens distortion removed. A pure
// rotation about the camera centre, i.e. the homography
//   view_from_photo = K_view * view_from_cam * K_photo^-1
// (plus the distortion model), applied through a remap (OpenCV).
//
// Frames: "photo" = photo pixels (contract.md convention, top-left pixel
// centre at (0, 0)); "cam" = the real camera (x right, y down, z forward);
// "view" = the virtual nadir camera (same axes, z straight down), pixels of
// the view with its principal point at its centre.
//
// Attitude (DJI gimbal convention, core/gimbal.h): pitch -90 = straight down
// (tilt from nadir = pitch + 90, forward, towards the image top); roll
// positive = the camera's right side down, near nadir the optical axis
// tilted towards the image's left.

#include <Eigen/Core>

#include "core/camera.h"
#include "core/image.h"

namespace geoalign {

struct StabilisedView {
  ImageU8 image;  // RGB
  ImageU8 mask;   // 255 where the photo covers the view
  double focal_px = 0;
  Eigen::Vector2d principal_px = Eigen::Vector2d::Zero();  // view pixels: the nadir point
  Eigen::Matrix3d view_from_cam = Eigen::Matrix3d::Identity();
};

// The rotation of the real camera in the view's frame (columns: the camera's
// axes in view coordinates) for a tilt from nadir and a roll (degrees):
// core/gimbal.h's attitude at pitch tilt - 90 seen from the nadir one.
Eigen::Matrix3d ViewFromCam(double tilt_deg, double roll_deg);

// `photo` RGB; `camera` its model (COLMAP conventions, photo's size). The view
// has the photo's aspect, its longer side at most `max_px`, the focal length
// scaled with it. Throws std::invalid_argument for an empty photo or a camera
// of another size.
StabilisedView MakeStabilisedView(const ImageU8& photo, const Camera& camera, double tilt_deg,
                                  double roll_deg, int max_px);

// The spread of the view's grey levels where the photo covers it (the
// standard deviation of (R + G + B) / 3, 0..255): a blank photo (a lens cap,
// fog, a white wall) has next to none and nothing to register.
double ViewTextureStd(const StabilisedView& view);

// The view's ray of a view pixel mapped back to the real camera's normalised
// image plane (x/z, y/z, undistorted).
Eigen::Vector2d CamNormalisedFromView(const StabilisedView& view, const Eigen::Vector2d& view_px);

}  // namespace geoalign
