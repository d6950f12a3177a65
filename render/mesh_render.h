#pragma once
// A nadir view of a triangle mesh (ray cast, render/raycaster.h): vertex
// colours interpolated at the hit, or grey shaded by the normal when the mesh
// has none; pixels without a hit get the background and alpha 0.

#include <cstddef>

#include "core/image.h"
#include "core/scene.h"
#include "render/view.h"

namespace geoalign {

struct MeshRenderOptions {
  Eigen::Vector3f background = Eigen::Vector3f::Zero();  // 0..1
  int num_threads = 0;                                   // 0 = all cores
  bool IsValid(std::string* error) const;                // background 0..1, threads >= 0
};

// RGBA 8 bits. Throws std::invalid_argument for an invalid view or mesh.
ImageU8 RenderMeshNadir(const TriangleMesh& mesh, const NadirView& view,
                        const MeshRenderOptions& options = {});

}  // namespace geoalign
