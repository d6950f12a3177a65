// The splats' export in the output CRS (georef/splats_export.h): positions
// exact like model_geo.ply's, view-dependent colour following the rotation
// (the SH coefficients rotated), and the glTF read back by tinygltf with the
// KHR_gaussian_splatting attributes intact.
#include "georef/splats_export.h"

#include <cmath>
#include <cstring>
#include <filesystem>
#include <random>

#include <gtest/gtest.h>
#include <tiny_gltf.h>

#include "core/ply_io.h"
#include "core/sh_basis.h"
#include "georef/sh_rotation.h"
#include "tests/georef/synthetic_georef.h"

namespace geoalign {
namespace {

namespace fs = std::filesystem;
using testing_georef::MakeSyntheticGeoref;

GeorefResult SyntheticGeorefResult(const std::string& name) {
  const fs::path dir = fs::path(GEOALIGN_TEST_TMP_DIR) / ("splats_export_" + name);
  fs::remove_all(dir);
  const auto s = MakeSyntheticGeoref(dir);
  GeorefOptions options;
  options.ground_height_m = s.h0;
  return ComputeGeoref(InputsOf(s), *GeoRaster::Open(s.satellite_tif), options);
}

// Splats of degree `degree` scattered over a few model units around `center`.
GaussianSplats RandomSplats(int n, int degree, const Eigen::Vector3d& center, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  std::normal_distribution<float> sh(0.0f, 0.5f);
  GaussianSplats s;
  s.origin = center;
  s.sh_degree = degree;
  for (int i = 0; i < n; ++i) {
    for (int d = 0; d < 3; ++d) s.positions.push_back(4 * u(rng));
    for (int c = 0; c < s.NumShCoefficients() * 3; ++c) s.sh.push_back(sh(rng));
    s.opacity_logit.push_back(2 * u(rng));
    for (int d = 0; d < 3; ++d) s.log_scales.push_back(-2.0f + u(rng));
    Eigen::Vector4f q(u(rng), u(rng), u(rng), u(rng));
    q.normalize();
    for (int d = 0; d < 4; ++d) s.rotations.push_back(q[d]);
  }
  return s;
}

Eigen::Vector3d Model(const GaussianSplats& s, size_t i) {
  return s.origin +
         Eigen::Vector3d(s.positions[3 * i], s.positions[3 * i + 1], s.positions[3 * i + 2]);
}

TEST(SplatsExport, PositionsExactScalesAndViewDependentColourFollowTheGeoreference) {
  const GeorefResult g = SyntheticGeorefResult("sh");
  const Eigen::Vector3d center = g.leveled_from_model.Inverse() * Eigen::Vector3d(5, -3, 0);
  const GaussianSplats model = RandomSplats(200, 3, center, 5);
  const GaussianSplats crs = SplatsInCrs(model, g);
  ASSERT_EQ(crs.size(), model.size());
  EXPECT_EQ(crs.origin, g.crs_offset);
  std::vector<Eigen::Vector3d> points;
  for (size_t i = 0; i < model.size(); ++i) points.push_back(Model(model, i));
  const std::vector<Eigen::Vector3d> exact = ExactCrsFromModel(g, points);
  const Eigen::Matrix3d r = g.crs_from_model.rotation.toRotationMatrix();
  std::mt19937 rng(3);
  std::normal_distribution<double> n01;
  const int k = model.NumShCoefficients();
  double worst_colour = 0, sh_change = 0;
  for (size_t i = 0; i < model.size(); ++i) {
    EXPECT_LT((Model(crs, i) - exact[i]).norm(), 2e-3) << i;
    for (int c = 0; c < 3; ++c) {  // metres per model unit, in log space
      EXPECT_NEAR(crs.log_scales[3 * i + c] - model.log_scales[3 * i + c],
                  std::log(g.crs_from_model.scale), 1e-5);
    }
    // The splat's axes turned by R: R_crs = R * R_model.
    const Eigen::Quaterniond qm(model.rotations[4 * i], model.rotations[4 * i + 1],
                                model.rotations[4 * i + 2], model.rotations[4 * i + 3]);
    const Eigen::Quaterniond qc(crs.rotations[4 * i], crs.rotations[4 * i + 1],
                                crs.rotations[4 * i + 2], crs.rotations[4 * i + 3]);
    EXPECT_LT((qc.toRotationMatrix() - r * qm.normalized().toRotationMatrix()).norm(), 1e-5);
    // Colour seen along d in the CRS = colour seen along R^-1 d in the model.
    for (int t = 0; t < 8; ++t) {
      const Eigen::Vector3d d = Eigen::Vector3d(n01(rng), n01(rng), n01(rng)).normalized();
      const Eigen::Vector3d want = EvaluateSh(3, &model.sh[i * k * 3], r.transpose() * d);
      const Eigen::Vector3d got = EvaluateSh(3, &crs.sh[i * k * 3], d);
      worst_colour = std::max(worst_colour, (got - want).cwiseAbs().maxCoeff());
      sh_change = std::max(sh_change, (EvaluateSh(3, &model.sh[i * k * 3], d) - want).norm());
    }
  }
  EXPECT_LT(worst_colour, 1e-5);
  EXPECT_GT(sh_change, 0.1) << "the rotation is too small for the test to mean anything";
}

TEST(SplatsExport, GeoPlyKeepsTheOffsetAndTheCrs) {
  const GeorefResult g = SyntheticGeorefResult("ply");
  const GaussianSplats crs = SplatsInCrs(
      RandomSplats(50, 1, g.leveled_from_model.Inverse() * Eigen::Vector3d(5, -3, 0), 9), g);
  const fs::path path = fs::path(GEOALIGN_TEST_TMP_DIR) / "splats_export_ply" / "splats_geo.ply";
  WriteSplatsGeoPly(path.string(), crs, g);
  std::vector<std::string> comments;
  const GaussianSplats back = ReadSplatsPly(path.string(), &comments);
  EXPECT_EQ(back.origin, g.crs_offset);
  EXPECT_EQ(back.sh_degree, 1);
  EXPECT_EQ(back.positions, crs.positions);
  EXPECT_EQ(back.sh, crs.sh);
  bool names_crs = false;
  for (const auto& c : comments) names_crs |= c.find("EPSG:" + std::to_string(g.epsg)) != c.npos;
  EXPECT_TRUE(names_crs);
}

// The float VEC-n accessor `name` of the primitive, read through its buffer view.
std::vector<float> ReadAccessor(const tinygltf::Model& m, const tinygltf::Primitive& p,
                                const std::string& name, int components) {
  const auto it = p.attributes.find(name);
  if (it == p.attributes.end()) return {};
  const tinygltf::Accessor& a = m.accessors[it->second];
  EXPECT_EQ(a.componentType, TINYGLTF_COMPONENT_TYPE_FLOAT) << name;
  EXPECT_EQ(tinygltf::GetNumComponentsInType(a.type), components) << name;
  const tinygltf::BufferView& v = m.bufferViews[a.bufferView];
  std::vector<float> out(a.count * components);
  std::memcpy(out.data(), m.buffers[v.buffer].data.data() + v.byteOffset + a.byteOffset,
              out.size() * sizeof(float));
  return out;
}

TEST(SplatsExport, GlbReadBackByTinygltfWithTheExtensionsAttributes) {
  const GeorefResult g = SyntheticGeorefResult("glb");
  const GaussianSplats crs = SplatsInCrs(
      RandomSplats(64, 2, g.leveled_from_model.Inverse() * Eigen::Vector3d(5, -3, 0), 11), g);
  const fs::path path = fs::path(GEOALIGN_TEST_TMP_DIR) / "splats_export_glb" / "splats.glb";
  WriteSplatsGlb(path.string(), crs, g);

  tinygltf::Model m;
  tinygltf::TinyGLTF loader;
  std::string err, warn;
  ASSERT_TRUE(loader.LoadBinaryFromFile(&m, &err, &warn, path.string())) << err;
  ASSERT_EQ(m.extensionsUsed, std::vector<std::string>{"KHR_gaussian_splatting"});
  ASSERT_EQ(m.meshes.size(), 1u);
  ASSERT_EQ(m.meshes[0].primitives.size(), 1u);
  const tinygltf::Primitive& p = m.meshes[0].primitives[0];
  EXPECT_EQ(p.mode, TINYGLTF_MODE_POINTS);
  ASSERT_TRUE(p.extensions.count("KHR_gaussian_splatting"));
  EXPECT_EQ(p.extensions.at("KHR_gaussian_splatting").Get("kernel").Get<std::string>(), "ellipse");
  // 4 + 3 + 5 attributes for degree 2.
  EXPECT_EQ(p.attributes.size(), 12u);

  const size_t n = crs.size();
  const std::vector<float> pos = ReadAccessor(m, p, "POSITION", 3);
  const std::vector<float> col = ReadAccessor(m, p, "COLOR_0", 4);
  const std::vector<float> rot = ReadAccessor(m, p, "KHR_gaussian_splatting:ROTATION", 4);
  const std::vector<float> scl = ReadAccessor(m, p, "KHR_gaussian_splatting:SCALE", 3);
  ASSERT_EQ(pos.size(), 3 * n);
  ASSERT_EQ(col.size(), 4 * n);
  ASSERT_EQ(rot.size(), 4 * n);
  ASSERT_EQ(scl.size(), 3 * n);
  EXPECT_EQ(pos, crs.positions);
  const int k = crs.NumShCoefficients();
  for (size_t i = 0; i < n; ++i) {
    EXPECT_NEAR(col[4 * i + 3], 1 / (1 + std::exp(-crs.opacity_logit[i])), 1e-6);
    for (int c = 0; c < 3; ++c) {
      EXPECT_NEAR(col[4 * i + c], std::clamp(0.5 + sh_basis::kC0 * crs.sh[i * k * 3 + c], 0.0, 1.0),
                  1e-6);
      EXPECT_NEAR(scl[3 * i + c], std::exp(crs.log_scales[3 * i + c]), 1e-6);
    }
    // x y z w, the same rotation as the PLY's w x y z (up to sign).
    const Eigen::Quaternionf a(rot[4 * i + 3], rot[4 * i], rot[4 * i + 1], rot[4 * i + 2]);
    const Eigen::Quaternionf b(crs.rotations[4 * i], crs.rotations[4 * i + 1],
                               crs.rotations[4 * i + 2], crs.rotations[4 * i + 3]);
    EXPECT_NEAR(std::abs(a.dot(b.normalized())), 1.0, 1e-6);
  }
  for (int l = 1; l <= 2; ++l) {
    for (int c = 0; c < 2 * l + 1; ++c) {
      const std::string name =
          "KHR_gaussian_splatting:SH_DEGREE_" + std::to_string(l) + "_COEF_" + std::to_string(c);
      const std::vector<float> coef = ReadAccessor(m, p, name, 3);
      ASSERT_EQ(coef.size(), 3 * n) << name;
      for (size_t i = 0; i < n; ++i) {
        for (int ch = 0; ch < 3; ++ch) {
          EXPECT_EQ(coef[3 * i + ch], crs.sh[(i * k + l * l + c) * 3 + ch]) << name;
        }
      }
    }
  }
  // The CRS and the offset in the asset's extras.
  const tinygltf::Value& extras = m.asset.extras;
  EXPECT_EQ(extras.Get("crs").Get<std::string>(), "EPSG:" + std::to_string(g.epsg));
  EXPECT_EQ(extras.Get("epsg").GetNumberAsInt(), g.epsg);
  ASSERT_EQ(extras.Get("offset").ArrayLen(), 3u);
  for (int c = 0; c < 3; ++c) {
    EXPECT_DOUBLE_EQ(extras.Get("offset").Get(c).GetNumberAsDouble(), g.crs_offset[c]);
  }
}

}  // namespace
}  // namespace geoalign
