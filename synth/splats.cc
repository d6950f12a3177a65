#include "synth/splats.h"

#include <cmath>
#include <map>
#include <stdexcept>
#include <vector>

#include <Eigen/Geometry>

#include "core/error.h"
#include "core/json_io.h"
#include "core/parallel.h"
#include "core/ply_io.h"
#include "core/sh_basis.h"
#include "core/umeyama.h"
#include "georef/apply.h"
#include "reconstruct/workspace.h"

namespace geoalign {

namespace fs = std::filesystem;

bool SynthSplatOptions::IsValid(std::string* error) const {
  if (!(spacing_m > 0) || !std::isfinite(spacing_m)) {
    return *error = "splat spacing must be > 0 m", false;
  }
  if (!(half_extent_m > 0) || half_extent_m / spacing_m > 5000) {
    return *error = "splat area: half extent must be > 0 and at most 5000 spacings", false;
  }
  if (!(tangent_sigma > 0) || !(normal_sigma > 0)) {
    return *error = "splat sigmas must be > 0", false;
  }
  if (!(opacity > 0 && opacity < 1)) return *error = "splat opacity must be in (0, 1)", false;
  return true;
}

GaussianSplats SynthWorldSplats(const SynthWorld& world, const RayCaster& caster,
                                const SynthAppearance& look, const SynthSplatOptions& o) {
  std::string error;
  if (!o.IsValid(&error)) throw std::invalid_argument("SynthWorldSplats: " + error);
  const int n = static_cast<int>(std::floor(2 * o.half_extent_m / o.spacing_m));
  const double z_top = caster.BoundsMax().z() + 10.0;
  struct Cell {
    bool hit = false;
    Eigen::Vector3d position;
    Eigen::Vector3f normal, rgb;
  };
  std::vector<Cell> cells(static_cast<size_t>(n) * n);
  ParallelFor(
      0, static_cast<int64_t>(n),
      [&](int64_t row, int) {
        for (int col = 0; col < n; ++col) {
          Ray ray;
          ray.origin =
              Eigen::Vector3d(o.center.x() - o.half_extent_m + (col + 0.5) * o.spacing_m,
                              o.center.y() + o.half_extent_m - (row + 0.5) * o.spacing_m, z_top);
          ray.direction = Eigen::Vector3d(0, 0, -1);
          ray.cone_radius = 0.5 * o.spacing_m;
          const RayHit hit = caster.Intersect(ray);
          if (!hit.hit) continue;
          Cell& c = cells[static_cast<size_t>(row) * n + col];
          c.hit = true;
          c.position = hit.position;
          c.normal = hit.normal.squaredNorm() > 0 ? hit.normal : hit.geometric_normal;
          c.rgb = world.Shade(caster, ray, hit, look);
        }
      },
      o.num_threads);
  GaussianSplats s;
  s.origin = Eigen::Vector3d(std::round(o.center.x()), std::round(o.center.y()), 0.0);
  const float log_tangent = static_cast<float>(std::log(o.tangent_sigma * o.spacing_m));
  const float log_normal = static_cast<float>(std::log(o.normal_sigma * o.spacing_m));
  const float logit = static_cast<float>(std::log(o.opacity / (1 - o.opacity)));
  for (const Cell& c : cells) {
    if (!c.hit) continue;
    const Eigen::Vector3d p = c.position - s.origin;
    for (int k = 0; k < 3; ++k) s.positions.push_back(static_cast<float>(p[k]));
    for (int k = 0; k < 3; ++k) {
      s.sh.push_back(static_cast<float>((c.rgb[k] - 0.5) / sh_basis::kC0));
    }
    s.opacity_logit.push_back(logit);
    s.log_scales.insert(s.log_scales.end(), {log_tangent, log_tangent, log_normal});
    // The splat's local z along the surface normal.
    const Eigen::Quaterniond q = Eigen::Quaterniond::FromTwoVectors(
        Eigen::Vector3d::UnitZ(), c.normal.cast<double>().normalized());
    s.rotations.insert(s.rotations.end(), {static_cast<float>(q.w()), static_cast<float>(q.x()),
                                           static_cast<float>(q.y()), static_cast<float>(q.z())});
  }
  return s;
}

Sim3 ModelFromWorldOnCameras(const fs::path& truth_json, const fs::path& workspace, double* rms_m) {
  const Json truth = ReadJsonFile(truth_json);
  std::map<std::string, Eigen::Vector3d> world_centers;
  try {
    for (const Json& im : truth.at("images")) {
      const Json& c = im.at("center_world");
      world_centers[im.at("name").get<std::string>()] =
          Eigen::Vector3d(c.at(0).get<double>(), c.at(1).get<double>(), c.at(2).get<double>());
    }
  } catch (const std::exception& e) {
    throw BadInput(truth_json.string(), std::string("no images with center_world: ") + e.what());
  }
  const LeveledWorkspace lw = LoadLeveledWorkspace(workspace);
  std::vector<PosedImage> images = lw.images;
  TransformPosedImages(lw.leveled_from_model.Inverse(), &images);
  std::vector<Eigen::Vector3d> world, model;
  for (const PosedImage& im : images) {
    const auto it = world_centers.find(im.name);
    if (it == world_centers.end()) continue;
    world.push_back(it->second);
    model.push_back(CameraCenter(im));
  }
  const std::optional<Sim3> fit =
      world.size() >= 3 ? EstimateSim3Umeyama(world, model, true) : std::nullopt;
  if (!fit) {
    throw BadInput(workspace.string(),
                   "fewer than three cameras (or collinear ones) match " + truth_json.string());
  }
  if (rms_m) {
    double sum = 0;
    for (size_t i = 0; i < world.size(); ++i) {
      sum += ((*fit * world[i] - model[i]) / fit->scale).squaredNorm();
    }
    *rms_m = std::sqrt(sum / static_cast<double>(world.size()));
  }
  return *fit;
}

void PlaceSplatsInModel(const fs::path& splats_world_ply, const fs::path& truth_json,
                        const fs::path& workspace, const fs::path& out_ply) {
  GaussianSplats s = ReadSplatsPly(splats_world_ply.string());
  TransformSplats(ModelFromWorldOnCameras(truth_json, workspace), &s);
  WriteSplatsPly(out_ply.string(), s, {"geoalign synth: splats_world placed in the model frame"});
}

}  // namespace geoalign
