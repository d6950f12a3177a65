#pragma once
// Ray casting against triangle meshes and height grids (Embree 3 behind this
// header), with tile-parallel image rendering for pinhole (COLMAP camera
// models, distortion included) and orthographic views.
//
// Frames: every position here is in one "world" frame chosen by the caller.
// Internally Embree works in float relative to the scene's double-precision
// origin (the first mesh's origin), so large coordinates keep their precision.
//
// Pixels follow the project's convention (contract.md): the centre of the
// top-left pixel is (0, 0). Pinhole rays go through core/camera.h's
// CamFromImg with ColmapFromPixel at the boundary.

#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/camera.h"
#include "core/image.h"
#include "core/nadir_view.h"
#include "core/scene.h"
#include "core/transforms.h"

namespace geoalign {

// A ray in the world frame. `direction` need not be unit length, but the
// distances reported are in units of |direction| (use a unit direction to get
// metres). `cone_radius` and `cone_spread` describe the pixel's footprint: its
// radius at distance t is cone_radius + cone_spread * t (ray cones, for
// texture filtering in shaders).
struct Ray {
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  Eigen::Vector3d direction = Eigen::Vector3d(0, 0, -1);
  double t_near = 0.0;
  double t_far = std::numeric_limits<double>::infinity();
  double cone_radius = 0.0;
  double cone_spread = 0.0;

  Eigen::Vector3d At(double t) const { return origin + t * direction; }
  double FootprintRadiusAt(double t) const { return cone_radius + cone_spread * t; }
};

struct RayHit {
  bool hit = false;
  double distance = std::numeric_limits<double>::infinity();   // t along the ray
  Eigen::Vector3d position = Eigen::Vector3d::Zero();          // world frame
  Eigen::Vector3f geometric_normal = Eigen::Vector3f::Zero();  // unit, facing the ray
  Eigen::Vector3f normal = Eigen::Vector3f::Zero();  // shading normal (vertex normals when the
                                                     // mesh has them), unit, facing the ray
  int geometry_id = -1;                              // as returned by AddMesh / AddHeightGrid
  int primitive_id = -1;                             // triangle index within the geometry
  int material_id = -1;  // MeshAttributes::face_materials[primitive] (or the default)
  Eigen::Vector2f barycentric =
      Eigen::Vector2f::Zero();                   // Embree's (u, v): p = (1-u-v)p0+u p1+v p2
  Eigen::Vector2f uv = Eigen::Vector2f::Zero();  // interpolated texture coordinates (0 when none)
};

// Optional per-vertex and per-face data of a mesh.
struct MeshAttributes {
  std::vector<Eigen::Vector2f> uvs;      // empty or one per vertex
  std::vector<Eigen::Vector3f> normals;  // empty or one per vertex (shading normals)
  std::vector<int32_t> face_materials;   // empty or one per face
  int default_material = 0;              // when face_materials is empty
};

// A regular grid of heights: sample (col c, row r) is at
// x = origin_x + c * spacing, y = origin_y + r * spacing, z = heights[r * cols + c].
// (Rows go towards +y.)
struct HeightGrid {
  double origin_x = 0.0;
  double origin_y = 0.0;
  double spacing = 1.0;
  int cols = 0;
  int rows = 0;
  std::vector<float> heights;

  bool IsValid(std::string* error) const;
  double Height(int col, int row) const { return heights[static_cast<size_t>(row) * cols + col]; }
  // Bilinear height at (x, y), clamped to the grid.
  double HeightAt(double x, double y) const;
};

// Two triangles per grid cell, uv = (col / (cols-1), row / (rows-1)), vertex
// normals from central differences. Vertex positions relative to the mesh
// origin (origin_x, origin_y, 0).
void MeshFromHeightGrid(const HeightGrid& grid, TriangleMesh* mesh, MeshAttributes* attributes);

class RayCaster {
 public:
  RayCaster();
  ~RayCaster();
  RayCaster(const RayCaster&) = delete;
  RayCaster& operator=(const RayCaster&) = delete;

  // Adds geometry before Commit(); returns its geometry id (0, 1, ...).
  // Throws std::invalid_argument for bad indices or attribute sizes.
  int AddMesh(const TriangleMesh& mesh, const MeshAttributes& attributes = {});
  int AddHeightGrid(const HeightGrid& grid, int material_id = 0);
  // Builds the acceleration structure. Queries before Commit() throw.
  void Commit();

  // Closest hit within [t_near, t_far]. Thread-safe after Commit().
  RayHit Intersect(const Ray& ray) const;
  // True when anything lies within [t_near, t_far] (shadow rays).
  bool Occluded(const Ray& ray) const;
  // Occluded() of rays[0..n), into occluded[0..n): one call of Embree's
  // stream API, told the rays are coherent (neighbouring pixels' rays to one
  // camera). Thread-safe after Commit().
  void OccludedMany(const Ray* rays, int n, bool* occluded) const;
  // The closest hit's distance of rays[0..n) (Intersect()'s `distance`),
  // into distance[0..n): infinity where nothing is hit. One coherent stream,
  // as OccludedMany.
  void HitDistances(const Ray* rays, int n, float* distance) const;

  int NumGeometries() const;
  size_t NumTriangles() const;
  // World-frame bounds of all geometry (valid after Commit()).
  Eigen::Vector3d BoundsMin() const;
  Eigen::Vector3d BoundsMax() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// --- Image rendering -------------------------------------------------------

// Makes the ray through pixel (x, y) (project convention, may be fractional);
// returns false when the pixel has no ray (then the shader's miss colour is
// not asked and the pixel gets the background).
using RayGenerator = std::function<bool(double x, double y, Ray* ray)>;
// Colour (linear 0..1 RGB, clamped on output) of one sample. Called from the
// worker threads with their index (for per-thread state); must be thread-safe.
// Called for misses too (hit.hit == false).
using PixelShader =
    std::function<Eigen::Vector3f(const Ray& ray, const RayHit& hit, int thread_index)>;

struct RenderOptions {
  int tile_size = 16;        // pixels per tile side
  int samples_per_axis = 1;  // supersampling: n x n stratified samples per pixel
  int num_threads = 0;       // 0 = all cores
  Eigen::Vector3f background = Eigen::Vector3f::Zero();  // pixels without a ray
  bool IsValid(std::string* error) const;
};

// Renders width x height RGB 8-bit pixels (3 channels). Tiles are rendered in
// parallel (core ParallelFor); no heap allocation per pixel.
ImageU8 RenderImage(const RayCaster& caster, int width, int height, const RayGenerator& rays,
                    const PixelShader& shader, const RenderOptions& options = {});

// As RenderImage but only counts rays: for benchmarks. Returns the number of hits.
int64_t CastImageRays(const RayCaster& caster, int width, int height, const RayGenerator& rays,
                      int num_threads = 0);

// Rays of a pinhole camera (any core Camera model, distortion included) at
// pose cam_from_world. The camera's width/height are the image size.
RayGenerator PinholeRays(const Camera& camera, const Rigid3& cam_from_world);

// An orthographic view: the nadir sampling of contract.md's `render`
// (core/nadir_view.h; here in the caster's world frame), rays travelling
// along `direction` (default straight down) from height `z_top` (or from
// above `aim_z(x, y)` when given: the ray then passes through
// (x, y, aim_z(x, y)), e.g. an oblique satellite view orthorectified to the
// terrain).
struct OrthoView : NadirView {
  double z_top = 1e4;
  Eigen::Vector3d direction = Eigen::Vector3d(0, 0, -1);
  std::function<double(double x, double y)> aim_z;  // optional

  // NadirView::IsValid and a downward direction; `error` may be null.
  bool IsValid(std::string* error) const;
  // World (x, y) of pixel (j, i): NadirView::ModelFromPixel.
  Eigen::Vector2d WorldFromPixel(double j, double i) const { return ModelFromPixel({j, i}); }
};
RayGenerator OrthoRays(const OrthoView& view);

}  // namespace geoalign
