#include "synth/model_truth.h"

#include <map>
#include <optional>
#include <string>
#include <vector>

#include "core/camera.h"
#include "core/error.h"
#include "core/transforms.h"
#include "core/umeyama.h"

namespace geoalign {

namespace {

struct Fit {
  double scale = 0;
  double rms = 0;
};

Fit FitScale(const std::vector<Eigen::Vector3d>& model, const std::vector<Eigen::Vector3d>& truth,
             const std::string& what) {
  const std::optional<Sim3> fit =
      model.size() >= 3 ? EstimateSim3Umeyama(model, truth) : std::nullopt;
  if (!fit) throw BadInput("truth.json", "fewer than three " + what + " to fit");
  double ss = 0;
  for (size_t i = 0; i < model.size(); ++i) ss += (*fit * model[i] - truth[i]).squaredNorm();
  return {fit->scale, std::sqrt(ss / static_cast<double>(model.size()))};
}

Rigid3 PoseFromJson(const Json& m) {
  Eigen::Matrix<double, 3, 4> p;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 4; ++c) p(r, c) = m.at(r).at(c).get<double>();
  }
  return Rigid3(Eigen::Quaterniond(Eigen::Matrix3d(p.leftCols<3>())), p.col(3));
}

}  // namespace

ModelAgainstTruth CompareModelWithTruth(const ColmapModel& model, const Json& truth) {
  Camera lens;
  std::map<std::string, Rigid3> poses;
  try {
    const Json& c = truth.at("camera");
    lens.model = CameraModelFromName(c.at("model").get<std::string>());
    lens.width = c.at("width").get<int>();
    lens.height = c.at("height").get<int>();
    lens.params = c.at("params").get<std::vector<double>>();
    for (const Json& im : truth.at("images")) {
      poses[im.at("name").get<std::string>()] = PoseFromJson(im.at("cam_from_world"));
    }
  } catch (const std::exception& e) {
    throw BadInput("truth.json", std::string("no camera or images: ") + e.what());
  }
  ModelAgainstTruth out;
  std::vector<Eigen::Vector3d> cams_model, cams_true, points_model, points_true;
  for (const ColmapImage& im : model.images) {
    const auto it = poses.find(im.name);
    if (it == poses.end()) continue;
    cams_model.push_back(im.ProjectionCenter());
    cams_true.push_back(it->second.Inverse().translation);
  }
  const auto index = model.ImageIndexById();
  for (const ColmapPoint3D& p : model.points) {
    if (p.track.size() < 3) continue;
    Eigen::Matrix3d a = Eigen::Matrix3d::Zero();
    Eigen::Vector3d b = Eigen::Vector3d::Zero();
    bool known = true;
    for (const ColmapTrackElement& t : p.track) {
      const auto im = index.find(t.image_id);
      const ColmapImage* image = im == index.end() ? nullptr : &model.images[im->second];
      const auto pose = image ? poses.find(image->name) : poses.end();
      if (pose == poses.end() || t.point2D_idx >= image->points2D.size()) {
        known = false;
        break;
      }
      // The observation's ray from the true camera: its least-squares meeting point.
      const Eigen::Vector3d center = pose->second.Inverse().translation;
      const Eigen::Vector3d dir =
          (pose->second.rotation.inverse() * CamFromImg(lens, image->points2D[t.point2D_idx].xy))
              .normalized();
      const Eigen::Matrix3d perp = Eigen::Matrix3d::Identity() - dir * dir.transpose();
      a += perp;
      b += perp * center;
    }
    if (!known) continue;
    points_model.push_back(p.xyz);
    points_true.push_back(a.ldlt().solve(b));
  }
  const Fit cams = FitScale(cams_model, cams_true, "cameras");
  const Fit points = FitScale(points_model, points_true, "points");
  out.num_cameras = static_cast<int>(cams_model.size());
  out.num_points = static_cast<int>(points_model.size());
  out.camera_scale = cams.scale;
  out.point_scale = points.scale;
  out.camera_rms_m = cams.rms;
  out.point_rms_m = points.rms;
  out.spread_error_rel = points.scale / cams.scale - 1.0;
  return out;
}

}  // namespace geoalign
