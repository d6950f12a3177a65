#include "render/mesh_render.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "core/parallel.h"
#include "render/raycaster.h"

namespace geoalign {

bool MeshRenderOptions::IsValid(std::string* error) const {
  if (!(background.array() >= 0).all() || !(background.array() <= 1).all()) {
    return *error = "background must be 0..1 per channel", false;
  }
  if (num_threads < 0) return *error = "num_threads must be >= 0 (0 = all cores)", false;
  return true;
}

ImageU8 RenderMeshNadir(const TriangleMesh& mesh, const NadirView& view,
                        const MeshRenderOptions& options) {
  std::string error;
  if (!view.IsValid(&error) || !options.IsValid(&error)) {
    throw std::invalid_argument("RenderMeshNadir: " + error);
  }
  RayCaster caster;
  caster.AddMesh(mesh);
  caster.Commit();
  const bool colored = mesh.colors.size() == mesh.vertices.size() && !mesh.colors.empty();
  const double z_top = caster.BoundsMax().z() + 1.0 + 1e-3 * std::abs(caster.BoundsMax().z());
  ImageU8 out(view.width, view.height, 4, 0);
  ParallelFor(
      0, view.height,
      [&](int64_t i, int) {
        for (int j = 0; j < view.width; ++j) {
          const Eigen::Vector2d xy = view.ModelFromPixel(Eigen::Vector2d(j, i));
          Ray ray;
          ray.origin = Eigen::Vector3d(xy.x(), xy.y(), z_top);
          ray.direction = Eigen::Vector3d(0, 0, -1);
          const RayHit hit = caster.Intersect(ray);
          uint8_t* o = out.Pixel(j, static_cast<int>(i));
          Eigen::Vector3f rgb = options.background;
          if (hit.hit) {
            if (colored) {
              const Eigen::Vector3i& f = mesh.faces[hit.primitive_id];
              const float u = hit.barycentric.x(), v = hit.barycentric.y();
              rgb = ((1 - u - v) * mesh.colors[f[0]].cast<float>() +
                     u * mesh.colors[f[1]].cast<float>() + v * mesh.colors[f[2]].cast<float>()) /
                    255.0f;
            } else {
              rgb = Eigen::Vector3f::Constant(0.25f + 0.7f * std::abs(hit.geometric_normal.z()));
            }
          }
          for (int c = 0; c < 3; ++c) {
            o[c] = static_cast<uint8_t>(std::lround(std::clamp(rgb[c], 0.0f, 1.0f) * 255.0f));
          }
          o[3] = hit.hit ? 255 : 0;
        }
      },
      options.num_threads, 4);
  return out;
}

}  // namespace geoalign
