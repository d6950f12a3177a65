#pragma once
// The synthetic world of `geoalign synth`: library code with a seed.
//
// Frame "world": metres, x = East, y = North, z = Up, relative to an origin
// chosen by the caller (app/ puts it in the site's UTM zone: x = easting -
// origin easting, y = northing - origin northing, z = ellipsoidal height -
// origin height). The world covers [-half_extent, half_extent]^2.
//
// Contents: terrain with smooth relief (a height grid), roads with markings,
// parcels (meadows, crop rows, ploughed soil, yards), ponds, buildings (boxes
// with flat or gable roofs) and trees, all textured procedurally with
// band-limited multi-scale noise; or, instead of the procedural ground, a
// georeferenced raster draped at its true position (DrapedTexture).

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/image.h"
#include "core/scene.h"
#include "render/raycaster.h"

namespace geoalign {

struct SynthBuilding {
  Eigen::Vector2d center = Eigen::Vector2d::Zero();
  double length = 10, width = 8;  // along and across the yaw direction
  double yaw_rad = 0;             // direction of the length axis, from +x towards +y
  double base_z = 0;              // bottom (below the lowest ground point)
  double eave_z = 0;              // top of the walls
  double ridge_height = 0;        // above the eaves; 0 = flat roof
  uint64_t style_seed = 0;        // colours and patterns
};

struct SynthTree {
  Eigen::Vector2d center = Eigen::Vector2d::Zero();
  double ground_z = 0;
  double height = 8;
  double crown_radius = 3;
  bool conifer = false;
  uint64_t style_seed = 0;
};

struct SynthRoad {
  Eigen::Vector2d a = Eigen::Vector2d::Zero(), b = Eigen::Vector2d::Zero();
  double width = 7;
};

struct SynthPond {
  Eigen::Vector2d center = Eigen::Vector2d::Zero();
  double radius_x = 20, radius_y = 12, yaw_rad = 0;
  double level = 0;  // water surface height
  // Normalised radius (< 1 inside).
  double RadiusAt(const Eigen::Vector2d& p) const;
};

// A georeferenced raster resampled to a north-up world grid.
struct DrapedTexture {
  ImageU8 image;        // RGB; row 0 is the northern edge
  double origin_x = 0;  // world x of the centre of pixel (0, 0)
  double origin_y = 0;  // world y of the centre of pixel (0, 0)
  double texel_m = 1;   // metres per pixel
  bool empty() const { return image.empty(); }
  // Bilinear colour at world (x, y), 0..1; false outside.
  bool Sample(double x, double y, Eigen::Vector3f* rgb) const;
};

struct SynthWorldOptions {
  double half_extent_m = 400;      // the world covers [-h, h]^2
  double terrain_spacing_m = 2.0;  // height grid spacing
  double relief_m = 10.0;          // amplitude of the smooth relief
  // A regional slope on top (percent; the ground falls towards the compass
  // bearing slope_azimuth_deg), beside a random gentle one of up to 1%.
  double slope_percent = 0.0;
  double slope_azimuth_deg = 0.0;
  double building_density = 1.0;  // multiplier of the default density
  double tree_density = 1.0;
  int num_ponds = 2;
  bool buildings_and_trees = true;  // false when a raster is draped
  bool IsValid(std::string* error) const;
};

// Lighting and the look of one day.
struct SynthAppearance {
  Eigen::Vector3d sun_direction = Eigen::Vector3d(0.45, -0.55, 0.70);  // towards the sun
  float sun_intensity = 0.80f;
  float ambient = 0.35f;
  bool shadows = true;
  Eigen::Vector3f tint = Eigen::Vector3f::Ones();  // multiplies every colour
  float season = 0.0f;  // 0 = summer green .. 1 = dry late summer/autumn vegetation
  float exposure = 1.0f;
};

// Material ids in the ray caster: kind << 24 | object index.
enum class SynthKind : int {
  kTerrain = 0,
  kWater = 1,
  kWall = 2,
  kRoof = 3,
  kTree = 4,
  kTrunk = 5
};
inline int SynthMaterialId(SynthKind kind, int index) {
  return static_cast<int>(kind) << 24 | index;
}
inline SynthKind SynthKindOf(int material_id) { return static_cast<SynthKind>(material_id >> 24); }
inline int SynthIndexOf(int material_id) { return material_id & 0xFFFFFF; }

class SynthWorld {
 public:
  // Deterministic in (options, seed). Throws std::invalid_argument for bad options.
  static SynthWorld Generate(const SynthWorldOptions& options, uint64_t seed);

  const SynthWorldOptions& options() const { return options_; }
  uint64_t seed() const { return seed_; }
  const HeightGrid& terrain() const { return terrain_; }
  double TerrainHeight(double x, double y) const { return terrain_.HeightAt(x, y); }
  const std::vector<SynthBuilding>& buildings() const { return buildings_; }
  const std::vector<SynthTree>& trees() const { return trees_; }
  const std::vector<SynthRoad>& roads() const { return roads_; }
  const std::vector<SynthPond>& ponds() const { return ponds_; }

  // Drapes a raster over the ground (replaces the procedural ground texture).
  void SetTexture(DrapedTexture texture) { texture_ = std::move(texture); }
  const DrapedTexture& texture() const { return texture_; }

  // Another day's buildings: `num_removed` of them gone and `num_added` new
  // ones, chosen with `seed`. Returns the new list (this world is unchanged).
  std::vector<SynthBuilding> ChangedBuildings(int num_removed, int num_added, uint64_t seed,
                                              std::vector<int>* removed_indices) const;

  // The geometry as meshes (material ids per face as SynthMaterialId).
  // `buildings` defaults to this world's buildings.
  std::unique_ptr<RayCaster> BuildCaster(
      const std::vector<SynthBuilding>* buildings = nullptr) const;
  // The whole world as one mesh with vertex colours (albedo at vertices): for
  // other renderers' tests and for viewing in a mesh viewer.
  TriangleMesh ToMesh(const std::vector<SynthBuilding>* buildings = nullptr) const;

  // Surface colour (0..1 RGB, no lighting) of a hit, the texture band-limited
  // to `footprint_m` (the pixel's radius on the surface).
  Eigen::Vector3f Albedo(const RayHit& hit, double fp, const SynthAppearance& look,
                         const std::vector<SynthBuilding>* buildings = nullptr) const;
  // Lit colour: albedo * (ambient + sun * max(0, n.sun) * unshadowed).
  Eigen::Vector3f Shade(const RayCaster& caster, const Ray& ray, const RayHit& hit,
                        const SynthAppearance& look,
                        const std::vector<SynthBuilding>* buildings = nullptr) const;

 private:
  Eigen::Vector3f GroundAlbedo(double x, double y, double fp, const SynthAppearance& look) const;
  // GroundAlbedo's steps: the parcel's own pattern (and the distance to its
  // edge), then the field margins and stones, then the roads over them.
  Eigen::Vector3f ParcelAlbedo(double x, double y, double fp, double fine, double mid,
                               const SynthAppearance& look, double* edge_m) const;
  Eigen::Vector3f WithMarginsAndStones(Eigen::Vector3f rgb, double x, double y, double fp,
                                       double edge_m, const SynthAppearance& look) const;
  Eigen::Vector3f WithRoads(Eigen::Vector3f rgb, double x, double y, double fp, double fine,
                            double mid) const;
  Eigen::Vector3f VegetationTint(const Eigen::Vector3f& green, float season) const;

  SynthWorldOptions options_;
  uint64_t seed_ = 0;
  HeightGrid terrain_;
  std::vector<SynthBuilding> buildings_;
  std::vector<SynthTree> trees_;
  std::vector<SynthRoad> roads_;
  std::vector<SynthPond> ponds_;
  DrapedTexture texture_;
};

// The world's true albedo seen straight down (no shading, no shadows): the
// reference of true-orthophoto tests. Pixel sampling as contract.md's
// `render` (OrthoView). 3-channel RGB.
ImageU8 RenderAlbedoOrtho(const SynthWorld& world, const RayCaster& caster, const OrthoView& view,
                          int samples_per_axis = 2, int num_threads = 0);

}  // namespace geoalign
