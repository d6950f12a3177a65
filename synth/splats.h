#pragma once
// The generated world as 3D Gaussian splats, for tests and benches that need a
// splat model with known truth without a GPU trainer (`geoalign synth
// --splat-spacing M` writes OUT/splats_world.ply).
//
// Flat Gaussians on the surface seen straight down, one per grid cell: the
// position and normal where a vertical ray meets the world, the colour the
// survey's photos see there (the survey day's light, SynthWorld::Shade) as
// the degree-0 coefficient. Frame "world" (synth/survey.h).
//
// PlaceSplatsInModel puts them in the frame of a reconstruction of the
// survey, as a trainer run on that reconstruction would give them: through
// the similarity model_from_world fitted on the cameras (truth.json's
// center_world against the workspace's camera centres, by image name).

#include <filesystem>
#include <string>

#include <Eigen/Core>

#include "core/scene.h"
#include "core/transforms.h"
#include "render/raycaster.h"
#include "synth/world.h"

namespace geoalign {

struct SynthSplatOptions {
  Eigen::Vector2d center = Eigen::Vector2d::Zero();  // world XY of the area's centre
  double half_extent_m = 100;                        // the area is center +- half_extent
  double spacing_m = 1.0;                            // grid step (m)
  // Gaussian sigma along the surface / across it, in units of spacing_m.
  double tangent_sigma = 0.6;
  double normal_sigma = 0.05;
  double opacity = 0.99;  // sigmoid(opacity logit)
  int num_threads = 0;
  bool IsValid(std::string* error) const;
};

// Throws std::invalid_argument for invalid options.
GaussianSplats SynthWorldSplats(const SynthWorld& world, const RayCaster& caster,
                                const SynthAppearance& look, const SynthSplatOptions& options);

// model_from_world of a workspace WS reconstructed from a synth survey's
// photos (WS/model_leveled and WS/level.json give the model's cameras),
// fitted on the cameras both know; `rms_m`, when given, receives the fit's
// RMS camera residual in world metres. Throws BadInput naming a file that
// is missing or malformed, or when fewer than three cameras match.
Sim3 ModelFromWorldOnCameras(const std::filesystem::path& truth_json,
                             const std::filesystem::path& workspace, double* rms_m = nullptr);

// Reads the world splats (`splats_world_ply`), puts them in WS's model frame
// (ModelFromWorldOnCameras) and writes them to `out_ply`.
void PlaceSplatsInModel(const std::filesystem::path& splats_world_ply,
                        const std::filesystem::path& truth_json,
                        const std::filesystem::path& workspace,
                        const std::filesystem::path& out_ply);

}  // namespace geoalign
