#include "georef/splats_export.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include <tiny_gltf.h>

#include "core/error.h"
#include "core/file_util.h"
#include "core/ply_io.h"
#include "core/sh_basis.h"
#include "georef/apply.h"

namespace geoalign {

GaussianSplats SplatsInCrs(const GaussianSplats& splats_in_model, const GeorefResult& georef) {
  GaussianSplats s = splats_in_model;
  // Rotations, scales and SH through the local similarity; positions then exact.
  TransformSplats(georef.crs_from_model, &s, georef.crs_offset);
  std::vector<Eigen::Vector3d> model(s.size());
  for (size_t i = 0; i < s.size(); ++i) {
    const float* p = &splats_in_model.positions[3 * i];
    model[i] = splats_in_model.origin + Eigen::Vector3d(p[0], p[1], p[2]);
  }
  const std::vector<Eigen::Vector3d> crs = ExactCrsFromModel(georef, model);
  for (size_t i = 0; i < s.size(); ++i) {
    const Eigen::Vector3d q = crs[i] - georef.crs_offset;
    for (int k = 0; k < 3; ++k) s.positions[3 * i + k] = static_cast<float>(q[k]);
  }
  return s;
}

namespace {

std::string CrsComment(const GeorefResult& g, const char* what) {
  return std::string("geoalign ") + what + ": EPSG:" + std::to_string(g.epsg) + " (" + g.crs_name +
         "), z = metres above the WGS84 ellipsoid; world = offset + position";
}

// One float accessor (and its buffer view) over `values`, appended to the buffer.
int AddFloatAccessor(tinygltf::Model* m, const std::vector<float>& values, int type, int components,
                     bool with_bounds) {
  std::vector<unsigned char>& data = m->buffers[0].data;
  const size_t offset = data.size();
  data.resize(offset + values.size() * sizeof(float));
  std::memcpy(data.data() + offset, values.data(), values.size() * sizeof(float));
  tinygltf::BufferView view;
  view.buffer = 0;
  view.byteOffset = offset;
  view.byteLength = values.size() * sizeof(float);
  view.target = TINYGLTF_TARGET_ARRAY_BUFFER;
  m->bufferViews.push_back(view);
  tinygltf::Accessor a;
  a.bufferView = static_cast<int>(m->bufferViews.size()) - 1;
  a.componentType = TINYGLTF_COMPONENT_TYPE_FLOAT;
  a.count = values.size() / static_cast<size_t>(components);
  a.type = type;
  if (with_bounds) {
    a.minValues.assign(static_cast<size_t>(components), std::numeric_limits<double>::infinity());
    a.maxValues.assign(static_cast<size_t>(components), -std::numeric_limits<double>::infinity());
    for (size_t i = 0; i < values.size(); ++i) {
      const size_t c = i % static_cast<size_t>(components);
      a.minValues[c] = std::min(a.minValues[c], static_cast<double>(values[i]));
      a.maxValues[c] = std::max(a.maxValues[c], static_cast<double>(values[i]));
    }
  }
  m->accessors.push_back(a);
  return static_cast<int>(m->accessors.size()) - 1;
}

// The per-splat attribute arrays, in SplatGltfAttributeNames' order.
std::vector<std::vector<float>> GltfAttributeValues(const GaussianSplats& s) {
  const size_t n = s.size();
  const int k_count = s.NumShCoefficients();
  std::vector<std::vector<float>> v(4 + static_cast<size_t>(k_count - 1));
  v[0] = s.positions;
  v[1].reserve(4 * n);
  v[2].reserve(4 * n);
  v[3].reserve(3 * n);
  for (size_t i = 0; i < n; ++i) {
    for (int c = 0; c < 3; ++c) {
      const double rgb = 0.5 + sh_basis::kC0 * s.sh[i * k_count * 3 + c];
      v[1].push_back(static_cast<float>(std::clamp(rgb, 0.0, 1.0)));
    }
    v[1].push_back(static_cast<float>(1.0 / (1.0 + std::exp(-s.opacity_logit[i]))));
    Eigen::Vector4d q(s.rotations[4 * i], s.rotations[4 * i + 1], s.rotations[4 * i + 2],
                      s.rotations[4 * i + 3]);  // w x y z
    if (q.norm() > 0) q.normalize();
    v[2].insert(v[2].end(), {static_cast<float>(q[1]), static_cast<float>(q[2]),
                             static_cast<float>(q[3]), static_cast<float>(q[0])});
    for (int c = 0; c < 3; ++c) v[3].push_back(std::exp(s.log_scales[3 * i + c]));
    for (int k = 1; k < k_count; ++k) {
      for (int c = 0; c < 3; ++c) v[3 + k].push_back(s.sh[(i * k_count + k) * 3 + c]);
    }
  }
  return v;
}

}  // namespace

void WriteSplatsGeoPly(const std::string& path, const GaussianSplats& splats_in_crs,
                       const GeorefResult& georef) {
  WriteSplatsPly(path, splats_in_crs, {CrsComment(georef, "splats_geo")});
}

std::vector<std::string> SplatGltfAttributeNames(int sh_degree) {
  std::vector<std::string> names = {"POSITION", "COLOR_0", "KHR_gaussian_splatting:ROTATION",
                                    "KHR_gaussian_splatting:SCALE"};
  for (int l = 1; l <= sh_degree; ++l) {
    for (int n = 0; n < 2 * l + 1; ++n) {
      names.push_back("KHR_gaussian_splatting:SH_DEGREE_" + std::to_string(l) + "_COEF_" +
                      std::to_string(n));
    }
  }
  return names;
}

void WriteSplatsGlb(const std::string& path, const GaussianSplats& s, const GeorefResult& georef) {
  if (s.size() == 0) throw std::invalid_argument("WriteSplatsGlb: no splats");
  tinygltf::Model m;
  m.asset.version = "2.0";
  m.asset.generator = "geoalign";
  tinygltf::Value::Object extras;
  extras["crs"] = tinygltf::Value("EPSG:" + std::to_string(georef.epsg));
  extras["epsg"] = tinygltf::Value(georef.epsg);
  extras["crs_name"] = tinygltf::Value(georef.crs_name);
  extras["offset"] = tinygltf::Value(tinygltf::Value::Array{
      tinygltf::Value(georef.crs_offset.x()), tinygltf::Value(georef.crs_offset.y()),
      tinygltf::Value(georef.crs_offset.z())});
  extras["vertical"] = tinygltf::Value(std::string("metres above the WGS84 ellipsoid"));
  extras["up_axis"] = tinygltf::Value(std::string("z"));
  extras["sh_degree"] = tinygltf::Value(s.sh_degree);
  extras["generator"] = tinygltf::Value(CrsComment(georef, "splats"));
  m.asset.extras = tinygltf::Value(extras);
  m.extensionsUsed.push_back("KHR_gaussian_splatting");
  m.buffers.resize(1);

  tinygltf::Primitive prim;
  prim.mode = TINYGLTF_MODE_POINTS;
  const std::vector<std::string> names = SplatGltfAttributeNames(s.sh_degree);
  const std::vector<std::vector<float>> values = GltfAttributeValues(s);
  for (size_t a = 0; a < names.size(); ++a) {
    const bool vec4 = a == 1 || a == 2;
    prim.attributes[names[a]] =
        AddFloatAccessor(&m, values[a], vec4 ? TINYGLTF_TYPE_VEC4 : TINYGLTF_TYPE_VEC3,
                         vec4 ? 4 : 3, /*with_bounds=*/a == 0);
  }
  tinygltf::Value::Object ext;
  ext["kernel"] = tinygltf::Value(std::string("ellipse"));
  ext["projection"] = tinygltf::Value(std::string("perspective"));
  ext["sortingMethod"] = tinygltf::Value(std::string("cameraDistance"));
  ext["colorSpace"] = tinygltf::Value(std::string("srgb_rec709_display"));
  prim.extensions["KHR_gaussian_splatting"] = tinygltf::Value(ext);
  tinygltf::Mesh mesh;
  mesh.name = "splats";
  mesh.primitives.push_back(prim);
  m.meshes.push_back(mesh);
  tinygltf::Node node;
  node.mesh = 0;
  node.name = "splats (EPSG:" + std::to_string(georef.epsg) + " minus offset, z up)";
  // Column-major: glTF x = x, y = z (up), z = -y.
  node.matrix = {1, 0, 0, 0, 0, 0, -1, 0, 0, 1, 0, 0, 0, 0, 0, 1};
  m.nodes.push_back(node);
  tinygltf::Scene scene;
  scene.nodes.push_back(0);
  m.scenes.push_back(scene);
  m.defaultScene = 0;

  AtomicOutput out(path);
  tinygltf::TinyGLTF writer;
  if (!writer.WriteGltfSceneToFile(&m, out.temp_path().string(), /*embedImages=*/true,
                                   /*embedBuffers=*/true, /*prettyPrint=*/false,
                                   /*writeBinary=*/true)) {
    throw BadInput(path, "cannot write the glTF");
  }
  out.Commit();
}

}  // namespace geoalign
