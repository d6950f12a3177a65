#include "reconstruct/workspace.h"

#include <cmath>
#include <stdexcept>

#include "core/error.h"
#include "core/json_io.h"

namespace geoalign {
namespace fs = std::filesystem;

PointCloud PointCloudFromColmapModel(const ColmapModel& model) {
  PointCloud cloud;
  cloud.positions.reserve(model.points.size());
  cloud.colors.reserve(model.points.size());
  cloud.track_lengths.reserve(model.points.size());
  for (const auto& p : model.points) {
    cloud.positions.push_back(p.xyz);
    cloud.colors.push_back(p.rgb);
    cloud.track_lengths.push_back(static_cast<uint32_t>(p.track.size()));
  }
  return cloud;
}

std::vector<PosedImage> PosedImagesFromColmapModel(const ColmapModel& model,
                                                   const fs::path& images_dir) {
  const auto cameras = model.CameraIndexById();
  std::vector<PosedImage> images;
  images.reserve(model.images.size());
  for (const auto& im : model.images) {
    PosedImage posed;
    posed.name = im.name;
    posed.path = (images_dir / im.name).string();
    auto it = cameras.find(im.camera_id);
    if (it != cameras.end()) posed.camera = model.cameras[it->second];
    posed.cam_from_world = im.cam_from_world;
    images.push_back(std::move(posed));
  }
  return images;
}

LevelFile ReadLevelJson(const fs::path& path) {
  const Json j = ReadJsonFile(path);
  LevelFile level;
  try {
    const Eigen::MatrixXd m =
        MatrixFromJson(RequireField(j, "leveled_from_model"), 4, 4, "leveled_from_model");
    if ((m.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).norm() > 1e-9) {
      throw std::invalid_argument("leveled_from_model: last row is not [0, 0, 0, 1]");
    }
    level.leveled_from_model = Sim3::FromMatrix(m.topRows<3>());
    if (j.contains("plane")) {
      const Json& plane = j["plane"];
      if (!plane.is_array() || plane.size() != 4)
        throw std::invalid_argument("plane needs 4 values");
      Eigen::Vector4d p;
      for (int k = 0; k < 4; ++k) p[k] = plane[k].get<double>();
      level.plane_in_model = p;
    }
    if (j.contains("leveling") && j["leveling"].is_object()) {
      const Json& l = j["leveling"];
      if (l.contains("tilt_sigma_deg")) {
        const double sigma = l["tilt_sigma_deg"].get<double>();
        if (!(sigma >= 0) || !std::isfinite(sigma)) {
          throw std::invalid_argument("leveling.tilt_sigma_deg must be a number >= 0");
        }
        level.tilt_sigma_deg = sigma;
      }
      if (l.contains("up_source") && l["up_source"].is_string()) {
        level.up_source = l["up_source"].get<std::string>();
      }
    }
  } catch (const std::exception& e) {
    throw BadInput(path.string(), e.what());
  }
  return level;
}

LeveledWorkspace LoadLeveledWorkspace(const fs::path& workspace) {
  const fs::path model_dir = workspace / "model_leveled";
  const fs::path level_path = workspace / "level.json";
  const fs::path report_path = workspace / "reconstruct.json";
  std::error_code ec;
  for (const auto& p : {model_dir, level_path, report_path}) {
    if (!fs::exists(p, ec)) {
      throw BadInput(p.string(), "missing (run 'geoalign reconstruct' on this workspace first)");
    }
  }
  LeveledWorkspace ws;
  const LevelFile level = ReadLevelJson(level_path);
  if (!level.plane_in_model) throw BadInput(level_path.string(), "missing field 'plane'");
  ws.leveled_from_model = level.leveled_from_model;
  ws.plane_in_model = *level.plane_in_model;
  const Json report = ReadJsonFile(report_path);
  try {
    ws.images_dir = RequireField(report, "images_dir").get<std::string>();
  } catch (const std::exception& e) {
    throw BadInput(report_path.string(), e.what());
  }
  const ColmapModel model = ReadColmapModel(model_dir);
  ws.points = PointCloudFromColmapModel(model);
  ws.images = PosedImagesFromColmapModel(model, ws.images_dir);
  return ws;
}

}  // namespace geoalign
