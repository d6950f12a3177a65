#pragma once
// COLMAP sparse models (cameras, images, points3D) in the project's own
// types, read and written in both of COLMAP 3.8's formats (.bin and .txt).
// Only this folder knows COLMAP's formats (design.md).
//
// Conventions kept from COLMAP: image coordinates of 2D points use COLMAP's
// pixel convention (top-left pixel centre at (0.5, 0.5), see core/camera.h);
// a pose is `cam_from_world` (COLMAP's qvec w x y z and tvec).
//
// Order is kept: a model read from a file and written again lists its
// cameras, images and points in the order the file had them (COLMAP's own
// files round-trip byte for byte).

#include <cstdint>
#include <filesystem>
#include <string>
#include <unordered_map>
#include <vector>

#include <Eigen/Core>

#include "core/camera.h"
#include "core/transforms.h"

namespace geoalign {

constexpr int64_t kInvalidPoint3DId = -1;

struct ColmapPoint2D {
  Eigen::Vector2d xy = Eigen::Vector2d::Zero();  // COLMAP image coordinates
  int64_t point3D_id = kInvalidPoint3DId;
};

struct ColmapImage {
  uint32_t image_id = 0;
  std::string name;  // relative to the images folder, as COLMAP stores it
  uint32_t camera_id = 0;
  Rigid3 cam_from_world;
  std::vector<ColmapPoint2D> points2D;

  // Camera centre in the world frame.
  Eigen::Vector3d ProjectionCenter() const;
  int NumPoints3D() const;
};

struct ColmapTrackElement {
  uint32_t image_id = 0;
  uint32_t point2D_idx = 0;
};

struct ColmapPoint3D {
  uint64_t point3D_id = 0;
  Eigen::Vector3d xyz = Eigen::Vector3d::Zero();
  Eigen::Matrix<uint8_t, 3, 1> rgb = Eigen::Matrix<uint8_t, 3, 1>::Zero();
  double error = -1.0;  // mean reprojection error in pixels (-1 unknown)
  std::vector<ColmapTrackElement> track;
};

struct ColmapModel {
  std::vector<Camera> cameras;      // Camera::camera_id is COLMAP's id
  std::vector<ColmapImage> images;  // registered images only (as COLMAP writes them)
  std::vector<ColmapPoint3D> points;

  size_t NumObservations() const;  // sum of track lengths
  double MeanTrackLength() const;
  double MeanObservationsPerImage() const;
  // nullptr when absent. Linear search; use the index maps for many look-ups.
  const Camera* FindCamera(uint32_t camera_id) const;
  const ColmapImage* FindImage(uint32_t image_id) const;
  std::unordered_map<uint32_t, size_t> ImageIndexById() const;
  std::unordered_map<uint32_t, size_t> CameraIndexById() const;

  // Every id referenced exists, tracks and 2D points agree. False with a
  // reason otherwise.
  bool IsConsistent(std::string* error) const;

  // Applies new_from_old to the whole model: points x -> T * x, poses
  // cam_from_world -> cam_from_new (with the camera translation scaled so the
  // camera frame keeps its orientation and the image projections are unchanged).
  void Transform(const Sim3& new_from_old);
};

enum class ColmapModelFormat { kBinary, kText };

// Which format `dir` holds (cameras.bin or cameras.txt). Throws BadInput
// naming the folder when it holds neither.
ColmapModelFormat DetectColmapModelFormat(const std::filesystem::path& dir);

// Reads cameras/images/points3D.{bin,txt} from `dir` (format detected, binary
// preferred). Throws Error(kBadInput) naming the file on anything malformed.
ColmapModel ReadColmapModel(const std::filesystem::path& dir);
ColmapModel ReadColmapModelBinary(const std::filesystem::path& dir);
ColmapModel ReadColmapModelText(const std::filesystem::path& dir);

// Writes the three files into `dir` (created if needed), each atomically.
void WriteColmapModel(const ColmapModel& model, const std::filesystem::path& dir,
                      ColmapModelFormat format);
void WriteColmapModelBinary(const ColmapModel& model, const std::filesystem::path& dir);
void WriteColmapModelText(const ColmapModel& model, const std::filesystem::path& dir);

// Writes the model to a temporary folder beside `dir` and renames it over
// `dir` (replacing an older one), so `dir` is either complete or absent.
void WriteColmapModelFolderAtomic(const ColmapModel& model, const std::filesystem::path& dir,
                                  ColmapModelFormat format = ColmapModelFormat::kBinary);

}  // namespace geoalign
