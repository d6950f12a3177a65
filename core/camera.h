#pragma once
// Camera models matching COLMAP's (same names, ids, parameter order and
// distortion formulas), so parameters read from a COLMAP model mean the same
// thing here.
//
// Pixel convention: these functions use COLMAP's image coordinates, where the
// centre of the top-left pixel is (0.5, 0.5). The project's convention
// (contract.md, OpenCV's) puts it at (0, 0): use PixelFromColmap() /
// ColmapFromPixel() at the boundary.

#include <string>
#include <vector>

#include <Eigen/Core>

namespace geoalign {

enum class CameraModelId : int {
  kSimplePinhole = 0,  // f, cx, cy
  kPinhole = 1,        // fx, fy, cx, cy
  kSimpleRadial = 2,   // f, cx, cy, k
  kRadial = 3,         // f, cx, cy, k1, k2
  kOpenCV = 4,         // fx, fy, cx, cy, k1, k2, p1, p2
};

struct Camera {
  int camera_id = 1;
  CameraModelId model = CameraModelId::kSimplePinhole;
  int width = 0;
  int height = 0;
  std::vector<double> params;

  double FocalX() const;
  double FocalY() const;
  double PrincipalX() const;
  double PrincipalY() const;
  // Parameter count and name checks; false with a reason otherwise.
  bool IsValid(std::string* error) const;
};

// Number of parameters, name ("SIMPLE_RADIAL"...), parsing from a name or id.
int CameraModelNumParams(CameraModelId model);
std::string CameraModelName(CameraModelId model);
// Throws std::invalid_argument for an unknown name or id (the callers that
// read files turn that into BadInput naming the file).
CameraModelId CameraModelFromName(const std::string& name);
CameraModelId CameraModelFromId(int id);

// Distortion of normalised coordinates uv = (x/z, y/z): returns the distorted ones.
Eigen::Vector2d Distort(const Camera& camera, const Eigen::Vector2d& uv);
// Inverse of Distort by Newton iteration (as COLMAP's IterativeUndistortion).
Eigen::Vector2d Undistort(const Camera& camera, const Eigen::Vector2d& distorted);

// Camera frame (x right, y down, z forward) to COLMAP image coordinates.
// Points with z <= 0 give a non-finite result.
Eigen::Vector2d ImgFromCam(const Camera& camera, const Eigen::Vector3d& point_in_cam);
// COLMAP image coordinates xy to the ray direction in the camera frame (z = 1).
Eigen::Vector3d CamFromImg(const Camera& camera, const Eigen::Vector2d& xy);

inline Eigen::Vector2d PixelFromColmap(const Eigen::Vector2d& colmap_xy) {
  return colmap_xy - Eigen::Vector2d(0.5, 0.5);
}
inline Eigen::Vector2d ColmapFromPixel(const Eigen::Vector2d& pixel_xy) {
  return pixel_xy + Eigen::Vector2d(0.5, 0.5);
}

}  // namespace geoalign
