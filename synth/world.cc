#include "synth/world.h"

#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>

#include "synth/noise.h"

namespace geoalign {
namespace {

constexpr double kPi = 3.14159265358979323846;

Eigen::Vector3f Rgb(int r, int g, int b) { return Eigen::Vector3f(r, g, b) / 255.0f; }
Eigen::Vector3f Mix(const Eigen::Vector3f& a, const Eigen::Vector3f& b, double t) {
  return a + static_cast<float>(t) * (b - a);
}

double DistanceToSegment(const Eigen::Vector2d& p, const Eigen::Vector2d& a,
                         const Eigen::Vector2d& b, double* along) {
  const Eigen::Vector2d ab = b - a;
  const double len2 = ab.squaredNorm();
  const double t = len2 > 0 ? std::clamp((p - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
  if (along) *along = t * std::sqrt(len2);
  return (p - (a + t * ab)).norm();
}

// Building-local coordinates: u along the length, v across, both from the centre.
Eigen::Vector2d BuildingLocal(const SynthBuilding& b, const Eigen::Vector2d& p) {
  const Eigen::Vector2d d = p - b.center;
  const double c = std::cos(b.yaw_rad), s = std::sin(b.yaw_rad);
  return Eigen::Vector2d(c * d.x() + s * d.y(), -s * d.x() + c * d.y());
}

bool InsideBuilding(const SynthBuilding& b, const Eigen::Vector2d& p, double margin) {
  const Eigen::Vector2d l = BuildingLocal(b, p);
  return std::abs(l.x()) < b.length / 2 + margin && std::abs(l.y()) < b.width / 2 + margin;
}

struct MeshBuilder {
  TriangleMesh mesh;
  MeshAttributes attributes;
  bool with_normals = false;
  int AddVertex(const Eigen::Vector3d& v, const Eigen::Vector3f& n = Eigen::Vector3f::UnitZ()) {
    mesh.vertices.push_back(v);
    if (with_normals) attributes.normals.push_back(n);
    return static_cast<int>(mesh.vertices.size()) - 1;
  }
  void AddTriangle(int a, int b, int c, int material) {
    mesh.faces.emplace_back(a, b, c);
    attributes.face_materials.push_back(material);
  }
  void AddQuad(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c,
               const Eigen::Vector3d& d, int material) {
    const int ia = AddVertex(a), ib = AddVertex(b), ic = AddVertex(c), id = AddVertex(d);
    AddTriangle(ia, ib, ic, material);
    AddTriangle(ia, ic, id, material);
  }
};

void AddBuilding(const SynthBuilding& b, int index, MeshBuilder* mb) {
  const double c = std::cos(b.yaw_rad), s = std::sin(b.yaw_rad);
  const Eigen::Vector2d ax(c, s), ay(-s, c);
  auto corner = [&](double u, double v, double z) {
    const Eigen::Vector2d p = b.center + u * ax + v * ay;
    return Eigen::Vector3d(p.x(), p.y(), z);
  };
  const double hl = b.length / 2, hw = b.width / 2;
  const int wall = SynthMaterialId(SynthKind::kWall, index);
  const int roof = SynthMaterialId(SynthKind::kRoof, index);
  const double us[4] = {-hl, hl, hl, -hl}, vs[4] = {-hw, -hw, hw, hw};
  for (int k = 0; k < 4; ++k) {
    const int k1 = (k + 1) % 4;
    mb->AddQuad(corner(us[k], vs[k], b.base_z), corner(us[k1], vs[k1], b.base_z),
                corner(us[k1], vs[k1], b.eave_z), corner(us[k], vs[k], b.eave_z), wall);
  }
  if (b.ridge_height <= 0) {
    mb->AddQuad(corner(-hl, -hw, b.eave_z), corner(hl, -hw, b.eave_z), corner(hl, hw, b.eave_z),
                corner(-hl, hw, b.eave_z), roof);
    return;
  }
  // Gable roof, ridge along the length, small overhang.
  const double o = 0.4, zr = b.eave_z + b.ridge_height;
  const double ze = b.eave_z - o * b.ridge_height / hw;
  mb->AddQuad(corner(-hl - o, -hw - o, ze), corner(hl + o, -hw - o, ze), corner(hl + o, 0, zr),
              corner(-hl - o, 0, zr), roof);
  mb->AddQuad(corner(-hl - o, hw + o, ze), corner(-hl - o, 0, zr), corner(hl + o, 0, zr),
              corner(hl + o, hw + o, ze), roof);
  for (double u : {-hl, hl}) {  // gables
    const int i0 = mb->AddVertex(corner(u, -hw, b.eave_z));
    const int i1 = mb->AddVertex(corner(u, hw, b.eave_z));
    const int i2 = mb->AddVertex(corner(u, 0, zr));
    mb->AddTriangle(i0, i1, i2, wall);
  }
}

void AddTree(const SynthTree& t, int index, MeshBuilder* mb) {
  const int crown = SynthMaterialId(SynthKind::kTree, index);
  const int segments = 10;
  if (t.conifer) {
    const double z0 = t.ground_z + 0.25 * t.height, z1 = t.ground_z + t.height;
    const int apex = mb->AddVertex({t.center.x(), t.center.y(), z1}, Eigen::Vector3f::UnitZ());
    std::vector<int> ring;
    const float slope = static_cast<float>(t.crown_radius / (z1 - z0));
    for (int k = 0; k < segments; ++k) {
      const double a = 2 * kPi * k / segments;
      const Eigen::Vector3f n =
          Eigen::Vector3f(static_cast<float>(std::cos(a)), static_cast<float>(std::sin(a)), slope)
              .normalized();
      ring.push_back(mb->AddVertex({t.center.x() + t.crown_radius * std::cos(a),
                                    t.center.y() + t.crown_radius * std::sin(a), z0},
                                   n));
    }
    for (int k = 0; k < segments; ++k)
      mb->AddTriangle(ring[k], ring[(k + 1) % segments], apex, crown);
    return;
  }
  // Ellipsoidal crown as a UV sphere.
  const int stacks = 5;
  const double zc = t.ground_z + t.height - t.crown_radius * 0.9;
  const double rz = t.crown_radius * 0.9;
  std::vector<int> grid;
  for (int i = 0; i <= stacks; ++i) {
    const double phi = kPi * i / stacks;  // 0 = top
    for (int k = 0; k < segments; ++k) {
      const double a = 2 * kPi * k / segments;
      const Eigen::Vector3d d(std::sin(phi) * std::cos(a), std::sin(phi) * std::sin(a),
                              std::cos(phi));
      const Eigen::Vector3d p(t.center.x() + t.crown_radius * d.x(),
                              t.center.y() + t.crown_radius * d.y(), zc + rz * d.z());
      grid.push_back(mb->AddVertex(p, d.cast<float>()));
    }
  }
  for (int i = 0; i < stacks; ++i) {
    for (int k = 0; k < segments; ++k) {
      const int a = grid[i * segments + k], b = grid[i * segments + (k + 1) % segments];
      const int c = grid[(i + 1) * segments + (k + 1) % segments], d = grid[(i + 1) * segments + k];
      mb->AddTriangle(a, d, c, crown);
      mb->AddTriangle(a, c, b, crown);
    }
  }
}

}  // namespace

double SynthPond::RadiusAt(const Eigen::Vector2d& p) const {
  const Eigen::Vector2d d = p - center;
  const double c = std::cos(yaw_rad), s = std::sin(yaw_rad);
  const double u = (c * d.x() + s * d.y()) / radius_x, v = (-s * d.x() + c * d.y()) / radius_y;
  return std::sqrt(u * u + v * v);
}

bool DrapedTexture::Sample(double x, double y, Eigen::Vector3f* rgb) const {
  if (image.empty()) return false;
  const double fx = (x - origin_x) / texel_m, fy = (origin_y - y) / texel_m;
  if (fx < 0 || fy < 0 || fx > image.width - 1 || fy > image.height - 1) return false;
  const int x0 = std::min(static_cast<int>(fx), image.width - 2);
  const int y0 = std::min(static_cast<int>(fy), image.height - 2);
  const float ax = static_cast<float>(fx - x0), ay = static_cast<float>(fy - y0);
  const int ch = image.channels;
  for (int c = 0; c < 3; ++c) {
    const int cc = std::min(c, ch - 1);
    const float v00 = image.Pixel(x0, y0)[cc], v10 = image.Pixel(x0 + 1, y0)[cc];
    const float v01 = image.Pixel(x0, y0 + 1)[cc], v11 = image.Pixel(x0 + 1, y0 + 1)[cc];
    (*rgb)[c] =
        ((1 - ay) * ((1 - ax) * v00 + ax * v10) + ay * ((1 - ax) * v01 + ax * v11)) / 255.0f;
  }
  return true;
}

bool SynthWorldOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& m) {
    if (error) *error = m;
    return false;
  };
  if (!(half_extent_m >= 20 && half_extent_m <= 20000))
    return fail("world half extent must be in 20..20000 m");
  if (!(terrain_spacing_m > 0.1)) return fail("terrain spacing must be > 0.1 m");
  if (half_extent_m * 2 / terrain_spacing_m > 8000)
    return fail("terrain grid too large (> 8000^2)");
  if (!(relief_m >= 0 && relief_m < 500)) return fail("relief must be in 0..500 m");
  if (!(slope_percent >= 0 && slope_percent <= 30)) return fail("slope must be in 0..30 %");
  if (!std::isfinite(slope_azimuth_deg)) return fail("slope azimuth must be a number");
  if (building_density < 0 || tree_density < 0) return fail("densities must be >= 0");
  if (num_ponds < 0 || num_ponds > 50) return fail("num_ponds must be in 0..50");
  return true;
}

namespace {

// SynthWorld::Generate's steps, in order, on one random sequence.
struct WorldBuilder {
  WorldBuilder(const SynthWorldOptions& o, uint64_t s)
      : options(o), seed(s), h(o.half_extent_m), rng(HashU64(s)) {}

  const SynthWorldOptions& options;
  const uint64_t seed;
  const double h;
  std::mt19937_64 rng;
  std::uniform_real_distribution<double> unit{0.0, 1.0};
  HeightGrid terrain;
  std::vector<SynthRoad> roads;
  std::vector<SynthPond> ponds;
  std::vector<SynthBuilding> buildings;
  std::vector<SynthTree> trees;

  double uniform(double a, double b) { return a + (b - a) * unit(rng); }
  double TerrainHeight(double x, double y) const { return terrain.HeightAt(x, y); }
  bool NearRoad(const Eigen::Vector2d& p, double margin) const {
    for (const SynthRoad& r : roads) {
      if (DistanceToSegment(p, r.a, r.b, nullptr) < r.width / 2 + margin) return true;
    }
    return false;
  }
  bool InPond(const Eigen::Vector2d& p, double margin_factor) const {
    for (const SynthPond& q : ponds) {
      if (q.RadiusAt(p) < margin_factor) return true;
    }
    return false;
  }

  // 1. Terrain: smooth relief, a gentle regional slope, the ground at the
  // origin at z = 0.
  void Terrain() {
    HeightGrid& g = terrain;
    g.spacing = options.terrain_spacing_m;
    g.cols = g.rows = static_cast<int>(std::ceil(2 * h / g.spacing)) + 1;
    g.origin_x = g.origin_y = -h;
    g.heights.resize(static_cast<size_t>(g.cols) * g.rows);
    const uint64_t relief_seed = HashCombine(seed, 101);
    const double downhill = RadFromDeg(options.slope_azimuth_deg);
    const double slope_x = uniform(-0.01, 0.01) - 0.01 * options.slope_percent * std::sin(downhill);
    const double slope_y = uniform(-0.01, 0.01) - 0.01 * options.slope_percent * std::cos(downhill);
    for (int r = 0; r < g.rows; ++r) {
      for (int c = 0; c < g.cols; ++c) {
        const double x = g.origin_x + c * g.spacing, y = g.origin_y + r * g.spacing;
        const double relief = Fbm2(relief_seed, x, y, 600.0, 75.0, 0.0, 0.5);
        g.heights[static_cast<size_t>(r) * g.cols + c] =
            static_cast<float>(options.relief_m * relief + slope_x * x + slope_y * y);
      }
    }
    // Shift so the ground at the origin is at z = 0.
    const double z0 = g.HeightAt(0, 0);
    for (float& v : g.heights) v -= static_cast<float>(z0);
  }

  // 2. Roads: two roughly north-south and two roughly east-west, one of each near the centre.
  void Roads() {
    for (int k = 0; k < 4; ++k) {
      const bool ns = k % 2 == 0;
      const double offset =
          k < 2 ? uniform(-0.15, 0.15) * h : uniform(0.35, 0.7) * h * (unit(rng) < 0.5 ? -1 : 1);
      const double angle = (ns ? kPi / 2 : 0.0) + uniform(-0.25, 0.25);
      const Eigen::Vector2d dir(std::cos(angle), std::sin(angle));
      const Eigen::Vector2d normal(-dir.y(), dir.x());
      SynthRoad road;
      road.a = offset * normal - 1.5 * h * dir;
      road.b = offset * normal + 1.5 * h * dir;
      road.width = k < 2 ? uniform(6.5, 8.0) : uniform(4.5, 6.0);
      roads.push_back(road);
    }
  }

  // 3. Ponds: away from the roads and each other, the level under the rim.
  void Ponds() {
    for (int k = 0; k < options.num_ponds; ++k) {
      for (int attempt = 0; attempt < 50; ++attempt) {
        SynthPond pond;
        pond.center = Eigen::Vector2d(uniform(-0.8, 0.8) * h, uniform(-0.8, 0.8) * h);
        pond.radius_x = uniform(15, 40);
        pond.radius_y = pond.radius_x * uniform(0.4, 0.9);
        pond.yaw_rad = uniform(0, kPi);
        if (NearRoad(pond.center, pond.radius_x + 10)) continue;
        bool clash = false;
        for (const SynthPond& q : ponds)
          clash |= (q.center - pond.center).norm() < q.radius_x + pond.radius_x + 20;
        if (clash) continue;
        double rim = 1e9;
        for (int i = 0; i < 32; ++i) {
          const double a = 2 * kPi * i / 32, c = std::cos(pond.yaw_rad), s = std::sin(pond.yaw_rad);
          const double u = pond.radius_x * std::cos(a), v = pond.radius_y * std::sin(a);
          rim = std::min(
              rim, TerrainHeight(pond.center.x() + c * u - s * v, pond.center.y() + s * u + c * v));
        }
        pond.level = rim - 0.3;
        ponds.push_back(pond);
        break;
      }
    }
  }

  // 4. The ponds carved into the terrain.
  void CarvePonds() {
    HeightGrid& g = terrain;
    for (const SynthPond& pond : ponds) {
      for (int r = 0; r < g.rows; ++r) {
        for (int c = 0; c < g.cols; ++c) {
          const Eigen::Vector2d p(g.origin_x + c * g.spacing, g.origin_y + r * g.spacing);
          const double rr = pond.RadiusAt(p);
          if (rr < 1.15) {
            float& z = g.heights[static_cast<size_t>(r) * g.cols + c];
            const double bottom = pond.level - 0.2 - 2.0 * std::max(0.0, 1 - rr * rr);
            z = static_cast<float>(
                std::min<double>(z, bottom + (z - bottom) * SmoothStep(0.9, 1.15, rr)));
          }
        }
      }
    }
  }

  // A building at `center` unless it would touch a road, a pond, another
  // building or the world's edge.
  bool TryBuilding(const Eigen::Vector2d& center, double yaw) {
    SynthBuilding b;
    b.center = center;
    b.yaw_rad = yaw;
    b.length = uniform(9, 26);
    b.width = uniform(7, std::min(16.0, b.length));
    if (std::abs(center.x()) > h - 20 || std::abs(center.y()) > h - 20) return false;
    const double radius = 0.5 * std::hypot(b.length, b.width);
    if (NearRoad(center, radius + 1) || InPond(center, 1.0 + radius / 15)) return false;
    for (const SynthBuilding& o : buildings) {
      if ((o.center - center).norm() < radius + 0.5 * std::hypot(o.length, o.width) + 3)
        return false;
    }
    double zmin = 1e9, zmax = -1e9;
    for (double u : {-0.5, 0.5}) {
      for (double v : {-0.5, 0.5}) {
        const double c = std::cos(yaw), s = std::sin(yaw);
        const Eigen::Vector2d p = center + Eigen::Vector2d(c * u * b.length - s * v * b.width,
                                                           s * u * b.length + c * v * b.width);
        const double z = TerrainHeight(p.x(), p.y());
        zmin = std::min(zmin, z);
        zmax = std::max(zmax, z);
      }
    }
    b.base_z = zmin - 1.0;
    const bool tall = unit(rng) < 0.25;
    b.eave_z = zmax + (tall ? uniform(7, 14) : uniform(3, 6));
    b.ridge_height = unit(rng) < 0.6 ? uniform(0.2, 0.45) * b.width : 0.0;
    b.style_seed = rng();
    buildings.push_back(b);
    return true;
  }

  // 5. Buildings along the roads (aligned with them) and a few farmsteads.
  void Buildings() {
    for (const SynthRoad& road : roads) {
      const Eigen::Vector2d dir = (road.b - road.a).normalized(), normal(-dir.y(), dir.x());
      const double yaw = std::atan2(dir.y(), dir.x());
      const double length = (road.b - road.a).norm();
      for (double t = uniform(0, 30); t < length; t += uniform(18, 40)) {
        for (int side : {-1, 1}) {
          if (unit(rng) > 0.55 * options.building_density) continue;
          const double setback = road.width / 2 + uniform(10, 20);
          TryBuilding(road.a + t * dir + side * setback * normal, yaw + uniform(-0.05, 0.05));
        }
      }
    }
    const int farms = static_cast<int>(std::round(options.building_density * h * h / 40000.0));
    for (int k = 0; k < farms; ++k) {
      const Eigen::Vector2d c(uniform(-0.9, 0.9) * h, uniform(-0.9, 0.9) * h);
      const double yaw = uniform(0, kPi);
      for (int j = 0; j < 4; ++j)
        TryBuilding(c + Eigen::Vector2d(uniform(-30, 30), uniform(-30, 30)), yaw);
    }
  }

  // A tree at `p` unless it would stand on a road, in a pond, in a building
  // or at the world's edge.
  void TryTree(const Eigen::Vector2d& p, bool conifer) {
    if (std::abs(p.x()) > h - 5 || std::abs(p.y()) > h - 5) return;
    if (NearRoad(p, 2.5) || InPond(p, 1.1)) return;
    for (const SynthBuilding& b : buildings) {
      if (InsideBuilding(b, p, 3.0)) return;
    }
    SynthTree t;
    t.center = p;
    t.conifer = conifer;
    t.height = conifer ? uniform(8, 18) : uniform(5, 13);
    t.crown_radius = conifer ? uniform(1.5, 3.0) : uniform(2.0, 4.5);
    t.ground_z = TerrainHeight(p.x(), p.y()) - 0.2;
    t.style_seed = rng();
    trees.push_back(t);
  }

  // 6. Trees: rows along roads, woods (clusters) and scattered ones.
  void Trees() {
    for (const SynthRoad& road : roads) {
      if (unit(rng) > 0.6) continue;
      const Eigen::Vector2d dir = (road.b - road.a).normalized(), normal(-dir.y(), dir.x());
      const double length = (road.b - road.a).norm();
      const int side = unit(rng) < 0.5 ? -1 : 1;
      const double start = uniform(0, length * 0.5), stop = start + uniform(0.2, 0.5) * length;
      for (double t = start; t < stop; t += uniform(8, 14)) {
        if (unit(rng) < 0.85 * options.tree_density) {
          TryTree(road.a + t * dir + side * (road.width / 2 + 4) * normal, false);
        }
      }
    }
    const int woods = static_cast<int>(std::round(options.tree_density * h * h / 60000.0));
    for (int k = 0; k < woods; ++k) {
      const Eigen::Vector2d c(uniform(-0.9, 0.9) * h, uniform(-0.9, 0.9) * h);
      const double radius = uniform(15, 40);
      const bool conifer = unit(rng) < 0.4;
      const int n = static_cast<int>(radius * radius / 25);
      for (int j = 0; j < n; ++j) {
        const double a = uniform(0, 2 * kPi), r = radius * std::sqrt(unit(rng));
        TryTree(c + r * Eigen::Vector2d(std::cos(a), std::sin(a)), conifer && unit(rng) < 0.9);
      }
    }
    const int scattered = static_cast<int>(options.tree_density * h * h / 2500.0);
    for (int k = 0; k < scattered; ++k) {
      TryTree(Eigen::Vector2d(uniform(-h, h), uniform(-h, h)), unit(rng) < 0.3);
    }
  }
};

}  // namespace

SynthWorld SynthWorld::Generate(const SynthWorldOptions& options, uint64_t seed) {
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument("SynthWorldOptions: " + error);
  WorldBuilder b(options, seed);
  b.Terrain();
  b.Roads();
  b.Ponds();
  b.CarvePonds();
  if (options.buildings_and_trees) {
    b.Buildings();
    b.Trees();
  }
  SynthWorld w;
  w.options_ = options;
  w.seed_ = seed;
  w.terrain_ = std::move(b.terrain);
  w.roads_ = std::move(b.roads);
  w.ponds_ = std::move(b.ponds);
  w.buildings_ = std::move(b.buildings);
  w.trees_ = std::move(b.trees);
  return w;
}

std::vector<SynthBuilding> SynthWorld::ChangedBuildings(int num_removed, int num_added,
                                                        uint64_t seed,
                                                        std::vector<int>* removed_indices) const {
  std::mt19937_64 rng(HashU64(seed));
  std::vector<int> order(buildings_.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int>(i);
  std::shuffle(order.begin(), order.end(), rng);
  std::vector<bool> removed(buildings_.size(), false);
  if (removed_indices) removed_indices->clear();
  for (int k = 0; k < std::min<int>(num_removed, static_cast<int>(order.size())); ++k) {
    removed[order[k]] = true;
    if (removed_indices) removed_indices->push_back(order[k]);
  }
  std::vector<SynthBuilding> out;
  for (size_t i = 0; i < buildings_.size(); ++i) {
    if (!removed[i]) out.push_back(buildings_[i]);
  }
  // New buildings: copies of existing ones' styles moved into free ground.
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const double h = options_.half_extent_m;
  int added = 0;
  for (int attempt = 0; attempt < 2000 && added < num_added; ++attempt) {
    SynthBuilding b;
    b.center = Eigen::Vector2d((unit(rng) * 1.6 - 0.8) * h, (unit(rng) * 1.6 - 0.8) * h);
    b.yaw_rad = unit(rng) * kPi;
    b.length = 10 + unit(rng) * 14;
    b.width = 7 + unit(rng) * 6;
    const double radius = 0.5 * std::hypot(b.length, b.width);
    bool ok = true;
    for (const SynthRoad& r : roads_)
      ok &= DistanceToSegment(b.center, r.a, r.b, nullptr) > r.width / 2 + radius + 2;
    for (const SynthPond& q : ponds_) ok &= q.RadiusAt(b.center) > 1.0 + radius / 10;
    for (const SynthBuilding& o : out)
      ok &= (o.center - b.center).norm() > radius + 0.5 * std::hypot(o.length, o.width) + 3;
    for (const SynthTree& t : trees_) ok &= (t.center - b.center).norm() > radius + t.crown_radius;
    if (!ok) continue;
    const double z = TerrainHeight(b.center.x(), b.center.y());
    b.base_z = z - 3.0;
    b.eave_z = z + 3 + unit(rng) * 5;
    b.ridge_height = unit(rng) < 0.5 ? 0.3 * b.width : 0.0;
    b.style_seed = rng();
    out.push_back(b);
    ++added;
  }
  return out;
}

std::unique_ptr<RayCaster> SynthWorld::BuildCaster(
    const std::vector<SynthBuilding>* buildings) const {
  if (!buildings) buildings = &buildings_;
  auto caster = std::make_unique<RayCaster>();
  caster->AddHeightGrid(terrain_, SynthMaterialId(SynthKind::kTerrain, 0));
  if (!ponds_.empty()) {
    MeshBuilder water;
    for (size_t k = 0; k < ponds_.size(); ++k) {
      const SynthPond& p = ponds_[k];
      const int centre = water.AddVertex({p.center.x(), p.center.y(), p.level});
      const int n = 48;
      std::vector<int> ring;
      const double c = std::cos(p.yaw_rad), s = std::sin(p.yaw_rad);
      for (int i = 0; i < n; ++i) {
        const double a = 2 * kPi * i / n;
        const double u = 1.1 * p.radius_x * std::cos(a), v = 1.1 * p.radius_y * std::sin(a);
        ring.push_back(
            water.AddVertex({p.center.x() + c * u - s * v, p.center.y() + s * u + c * v, p.level}));
      }
      for (int i = 0; i < n; ++i) {
        water.AddTriangle(centre, ring[i], ring[(i + 1) % n],
                          SynthMaterialId(SynthKind::kWater, static_cast<int>(k)));
      }
    }
    caster->AddMesh(water.mesh, water.attributes);
  }
  if (!buildings->empty()) {
    MeshBuilder mb;
    for (size_t i = 0; i < buildings->size(); ++i)
      AddBuilding((*buildings)[i], static_cast<int>(i), &mb);
    caster->AddMesh(mb.mesh, mb.attributes);
  }
  if (!trees_.empty()) {
    MeshBuilder mb;
    mb.with_normals = true;
    for (size_t i = 0; i < trees_.size(); ++i) AddTree(trees_[i], static_cast<int>(i), &mb);
    caster->AddMesh(mb.mesh, mb.attributes);
  }
  caster->Commit();
  return caster;
}

Eigen::Vector3f SynthWorld::VegetationTint(const Eigen::Vector3f& green, float season) const {
  const Eigen::Vector3f dry(green.mean() * 1.25f + 0.06f, green.mean() * 1.05f + 0.03f,
                            green.mean() * 0.55f);
  return Mix(green, dry, season);
}

Eigen::Vector3f SynthWorld::GroundAlbedo(double x, double y, double fp,
                                         const SynthAppearance& look) const {
  Eigen::Vector3f rgb;
  if (!texture_.empty()) {
    if (texture_.Sample(x, y, &rgb)) return rgb;
    return Rgb(90, 100, 80);
  }
  const uint64_t s = seed_;
  const double fine = Fbm2(HashCombine(s, 4), x, y, 8.0, 0.1, fp);
  const double mid = Fbm2(HashCombine(s, 5), x, y, 60.0, 4.0, fp);
  double edge = 0;
  rgb = ParcelAlbedo(x, y, fp, fine, mid, look, &edge);
  rgb = WithMarginsAndStones(rgb, x, y, fp, edge, look);
  return WithRoads(rgb, x, y, fp, fine, mid);
}

Eigen::Vector3f SynthWorld::ParcelAlbedo(double x, double y, double fp, double fine, double mid,
                                         const SynthAppearance& look, double* edge_m) const {
  const uint64_t s = seed_;
  Eigen::Vector3f rgb;
  // Parcels on a warped grid.
  const double wx = x + 18 * Fbm2(HashCombine(s, 1), x, y, 200, 50, 0);
  const double wy = y + 18 * Fbm2(HashCombine(s, 2), x, y, 200, 50, 0);
  const double parcel = 70;
  const int64_t pi = static_cast<int64_t>(std::floor(wx / parcel)),
                pj = static_cast<int64_t>(std::floor(wy / parcel));
  const uint64_t ph =
      HashCombine(HashCombine(s, 3 + static_cast<uint64_t>(pi)), static_cast<uint64_t>(pj));
  const double kind = HashUnit(ph);
  // Distance to the parcel edge (hedges / tracks).
  const double ex = std::abs(wx / parcel - std::floor(wx / parcel) - 0.5),
               ey = std::abs(wy / parcel - std::floor(wy / parcel) - 0.5);
  *edge_m = (0.5 - std::max(ex, ey)) * parcel;
  if (kind < 0.35) {  // meadow
    rgb = VegetationTint(Mix(Rgb(86, 120, 52), Rgb(120, 140, 70), HashUnit(ph >> 3)), look.season);
    rgb *= static_cast<float>(1 + 0.22 * fine + 0.15 * mid);
    // Clumps and flowers.
    const double clump = ValueNoise2(HashCombine(s, 6), x / 0.9, y / 0.9);
    if (clump > 0.8)
      rgb = Mix(rgb, Rgb(150, 145, 90), 0.6 * DetailWeight(0.9, fp) * SmoothStep(0.8, 0.9, clump));
  } else if (kind < 0.65) {  // crop rows
    const double angle = HashUnit(ph >> 5) * kPi;
    const double period = 0.8 + 1.0 * HashUnit(ph >> 7);
    const double along = x * std::cos(angle) + y * std::sin(angle);
    const double row = 0.5 + 0.5 * std::sin(2 * kPi * along / period);
    const Eigen::Vector3f plant =
        VegetationTint(Mix(Rgb(70, 110, 40), Rgb(140, 150, 60), HashUnit(ph >> 9)), look.season);
    const Eigen::Vector3f soil = Mix(Rgb(120, 95, 70), Rgb(150, 120, 85), HashUnit(ph >> 11));
    rgb = Mix(soil, plant, 0.5 + (row - 0.5) * DetailWeight(period, fp));
    rgb *= static_cast<float>(1 + 0.18 * fine + 0.1 * mid);
    const double gap = Fbm2(HashCombine(s, 7), x, y, 30, 3, fp);
    if (gap > 0.35) rgb = Mix(rgb, soil, SmoothStep(0.35, 0.5, gap));
  } else if (kind < 0.82) {  // ploughed soil
    const double angle = HashUnit(ph >> 5) * kPi;
    const double along = x * std::cos(angle) + y * std::sin(angle);
    const double furrow = std::sin(2 * kPi * along / 2.5);
    rgb = Mix(Rgb(115, 85, 60), Rgb(165, 130, 95), HashUnit(ph >> 13));
    rgb *= static_cast<float>(1 + 0.12 * furrow * DetailWeight(2.5, fp) + 0.25 * fine + 0.12 * mid);
  } else {  // yards and gravel with patches
    rgb = Mix(Rgb(150, 145, 135), Rgb(175, 165, 150), HashUnit(ph >> 15));
    rgb *= static_cast<float>(1 + 0.3 * fine + 0.15 * mid);
    const double patch = ValueNoise2(HashCombine(s, 8), x / 3.0, y / 3.0);
    if (patch > 0.7)
      rgb = Mix(rgb, VegetationTint(Rgb(90, 115, 60), look.season), SmoothStep(0.7, 0.8, patch));
  }
  return rgb;
}

Eigen::Vector3f SynthWorld::WithMarginsAndStones(Eigen::Vector3f rgb, double x, double y, double fp,
                                                 double edge, const SynthAppearance& look) const {
  const uint64_t s = seed_;
  // Field margins: a darker strip with bushes.
  if (edge < 1.5) {
    const double bush = Fbm2(HashCombine(s, 9), x, y, 4, 0.25, fp);
    rgb =
        Mix(rgb, VegetationTint(Rgb(60, 80, 40), look.season) * static_cast<float>(1 + 0.4 * bush),
            SmoothStep(1.5, 0.5, edge));
  }
  // Scattered stones / spots: blob features at several scales.
  for (int k = 0; k < 3; ++k) {
    const double size = 0.6 * (1 << k);
    if (DetailWeight(size, fp) <= 0) continue;
    const double v = ValueNoise2(HashCombine(s, 20 + k), x / size, y / size);
    if (v > 0.86) {
      const float shade =
          HashUnit2(s, static_cast<int64_t>(x / size), static_cast<int64_t>(y / size)) < 0.5
              ? 0.55f
              : 1.45f;
      rgb = Mix(rgb, rgb * shade, DetailWeight(size, fp) * SmoothStep(0.86, 0.92, v));
    }
  }
  return rgb;
}

Eigen::Vector3f SynthWorld::WithRoads(Eigen::Vector3f rgb, double x, double y, double fp,
                                      double fine, double mid) const {
  const uint64_t s = seed_;
  const Eigen::Vector2d p(x, y);
  // Roads with markings.
  for (const SynthRoad& road : roads_) {
    double along = 0;
    const double d = DistanceToSegment(p, road.a, road.b, &along);
    const double hw = road.width / 2;
    if (d > hw + 1.0) continue;
    Eigen::Vector3f asphalt = Rgb(82, 82, 86) * static_cast<float>(1 + 0.25 * fine + 0.1 * mid);
    const double patch = ValueNoise2(HashCombine(s, 30), along / 6.0, d / 2.0);
    if (patch > 0.75) asphalt *= 0.8f;
    const double line_w = 0.15;
    // Edge lines and a dashed centre line (3 m dash, 6 m gap).
    const double edge_line = SmoothStep(line_w + 0.05, line_w - 0.05, std::abs(d - (hw - 0.4)));
    const double dash = std::fmod(along, 9.0) < 3.0 ? 1.0 : 0.0;
    const double centre_line = dash * SmoothStep(line_w + 0.05, line_w - 0.05, d);
    const double line = std::max(edge_line, centre_line) * DetailWeight(0.3, fp * 0.5);
    asphalt = Mix(asphalt, Rgb(235, 235, 225), line);
    // Shoulder: gravel blending into the ground.
    const double w = SmoothStep(hw + 1.0, hw, d);
    rgb = Mix(rgb, d < hw ? asphalt : Rgb(160, 150, 130) * static_cast<float>(1 + 0.3 * fine), w);
  }
  return rgb;
}

Eigen::Vector3f SynthWorld::Albedo(const RayHit& hit, double fp, const SynthAppearance& look,
                                   const std::vector<SynthBuilding>* buildings) const {
  if (!buildings) buildings = &buildings_;
  if (!hit.hit) return Rgb(170, 190, 215);  // sky
  const double x = hit.position.x(), y = hit.position.y(), z = hit.position.z();
  const int index = SynthIndexOf(hit.material_id);
  Eigen::Vector3f rgb;
  switch (SynthKindOf(hit.material_id)) {
    case SynthKind::kTerrain:
      rgb = GroundAlbedo(x, y, fp, look);
      break;
    case SynthKind::kWater: {
      const double ripple = Fbm2(HashCombine(seed_, 40), x, y, 6, 0.5, fp);
      rgb = Rgb(38, 62, 70) * static_cast<float>(1 + 0.08 * ripple);
      const SynthPond& pond = ponds_[index];
      const double r = pond.RadiusAt(hit.position.head<2>());
      rgb = Mix(rgb, Rgb(70, 90, 70), SmoothStep(0.85, 1.0, r));  // shallow rim
      break;
    }
    case SynthKind::kWall: {
      const SynthBuilding& b = (*buildings)[index];
      const uint64_t st = b.style_seed;
      static const Eigen::Vector3f kWalls[4] = {Rgb(215, 205, 185), Rgb(175, 95, 70),
                                                Rgb(200, 200, 195), Rgb(190, 170, 130)};
      rgb = kWalls[st % 4] *
            static_cast<float>(1 + 0.1 * Fbm2(HashCombine(st, 1), x + z, y - z, 3, 0.2, fp));
      // Windows: a grid on the wall (horizontal coordinate along the wall, z).
      const Eigen::Vector2d l = BuildingLocal(b, hit.position.head<2>());
      const double hcoord = std::abs(std::abs(l.x()) - b.length / 2) < 0.05 ? l.y() : l.x();
      const double fx = std::fmod(hcoord + 100.0, 3.0), fz = std::fmod(z - b.base_z + 0.4, 3.0);
      if (fx > 0.9 && fx < 2.1 && fz > 1.4 && fz < 2.6 && z < b.eave_z - 0.5)
        rgb = Rgb(50, 60, 75) * static_cast<float>(1 + 0.3 * HashUnit(st >> 5));
      break;
    }
    case SynthKind::kRoof: {
      const SynthBuilding& b = (*buildings)[index];
      const uint64_t st = b.style_seed;
      const Eigen::Vector2d l = BuildingLocal(b, hit.position.head<2>());
      const double fine = Fbm2(HashCombine(st, 2), x, y, 4, 0.1, fp);
      if (b.ridge_height > 0) {
        static const Eigen::Vector3f kRoofs[4] = {Rgb(150, 60, 45), Rgb(90, 90, 95),
                                                  Rgb(110, 70, 50), Rgb(60, 75, 90)};
        rgb = kRoofs[(st >> 8) % 4];
        // Tile rows across the slope and a ridge cap.
        const double rows = std::sin(2 * kPi * std::abs(l.y()) / 0.35);
        rgb *= static_cast<float>(1 + 0.12 * rows * DetailWeight(0.35, fp) + 0.12 * fine);
        if (std::abs(l.y()) < 0.25) rgb *= 0.7f;
      } else {
        rgb = Mix(Rgb(120, 120, 115), Rgb(170, 168, 160), HashUnit(st >> 12));
        rgb *= static_cast<float>(1 + 0.25 * fine);
        // Parapet and rooftop units.
        if (b.length / 2 - std::abs(l.x()) < 0.4 || b.width / 2 - std::abs(l.y()) < 0.4)
          rgb = Rgb(200, 200, 195);
        const double ux = std::fmod(l.x() + 100.0, 7.0), uy = std::fmod(l.y() + 100.0, 5.0);
        if (ux > 2 && ux < 3.5 && uy > 1 && uy < 2.2)
          rgb = Rgb(210, 212, 215) * static_cast<float>(0.9 + 0.1 * fine);
      }
      break;
    }
    case SynthKind::kTree:
    case SynthKind::kTrunk: {
      const SynthTree& t = trees_[std::min<size_t>(index, trees_.size() - 1)];
      const Eigen::Vector3f base =
          t.conifer ? Rgb(40, 70, 45)
                    : Mix(Rgb(55, 95, 40), Rgb(85, 115, 50), HashUnit(t.style_seed));
      const double leaves =
          Fbm2(HashCombine(t.style_seed, 3), x + 0.7 * z, y - 0.7 * z, 2.5, 0.15, fp);
      rgb = VegetationTint(base, look.season * (t.conifer ? 0.2f : 1.0f)) *
            static_cast<float>(1 + 0.35 * leaves);
      break;
    }
    default:
      rgb = Rgb(255, 0, 255);
  }
  return rgb.cwiseProduct(look.tint).cwiseMax(0.0f);
}

Eigen::Vector3f SynthWorld::Shade(const RayCaster& caster, const Ray& ray, const RayHit& hit,
                                  const SynthAppearance& look,
                                  const std::vector<SynthBuilding>* buildings) const {
  const double footprint = ray.FootprintRadiusAt(hit.distance) /
                           std::max(0.2, std::abs(static_cast<double>(hit.normal.cast<double>().dot(
                                             ray.direction.normalized()))));
  const Eigen::Vector3f albedo = Albedo(hit, footprint, look, buildings);
  if (!hit.hit) return albedo * look.exposure;
  const Eigen::Vector3d sun = look.sun_direction.normalized();
  const double lambert = std::max(0.0, static_cast<double>(hit.normal.cast<double>().dot(sun)));
  double direct = lambert;
  if (look.shadows && lambert > 0) {
    Ray shadow;
    shadow.origin = hit.position + 0.02 * hit.geometric_normal.cast<double>();
    shadow.direction = sun;
    shadow.t_near = 0.01;
    if (caster.Occluded(shadow)) direct = 0;
  }
  const float light = static_cast<float>(look.ambient + look.sun_intensity * direct);
  return albedo * (light * look.exposure);
}

TriangleMesh SynthWorld::ToMesh(const std::vector<SynthBuilding>* buildings) const {
  if (!buildings) buildings = &buildings_;
  TriangleMesh mesh;
  MeshAttributes attributes;
  MeshFromHeightGrid(terrain_, &mesh, &attributes);
  const SynthAppearance look;
  std::vector<int> materials(mesh.faces.size(), SynthMaterialId(SynthKind::kTerrain, 0));
  auto append = [&](const MeshBuilder& mb) {
    const int base = static_cast<int>(mesh.vertices.size());
    for (const auto& v : mb.mesh.vertices) mesh.vertices.push_back(v - mesh.origin);
    for (const auto& f : mb.mesh.faces) mesh.faces.emplace_back(f.array() + base);
    materials.insert(materials.end(), mb.attributes.face_materials.begin(),
                     mb.attributes.face_materials.end());
  };
  MeshBuilder mb;
  for (size_t i = 0; i < buildings->size(); ++i)
    AddBuilding((*buildings)[i], static_cast<int>(i), &mb);
  append(mb);
  MeshBuilder tb;
  for (size_t i = 0; i < trees_.size(); ++i) AddTree(trees_[i], static_cast<int>(i), &tb);
  append(tb);
  // Vertex colours: the albedo of the first face using each vertex.
  mesh.colors.assign(mesh.vertices.size(), Eigen::Matrix<uint8_t, 3, 1>(0, 0, 0));
  std::vector<bool> done(mesh.vertices.size(), false);
  for (size_t f = 0; f < mesh.faces.size(); ++f) {
    for (int k = 0; k < 3; ++k) {
      const int v = mesh.faces[f][k];
      if (done[v]) continue;
      done[v] = true;
      RayHit hit;
      hit.hit = true;
      hit.position = mesh.origin + mesh.vertices[v];
      hit.material_id = materials[f];
      const Eigen::Vector3f c = Albedo(hit, 1.0, look, buildings) * 255.0f;
      for (int ch = 0; ch < 3; ++ch)
        mesh.colors[v][ch] = static_cast<uint8_t>(std::clamp(c[ch], 0.0f, 255.0f));
    }
  }
  return mesh;
}

ImageU8 RenderAlbedoOrtho(const SynthWorld& world, const RayCaster& caster, const OrthoView& view,
                          int samples_per_axis, int num_threads) {
  const SynthAppearance look;
  RenderOptions options;
  options.samples_per_axis = samples_per_axis;
  options.num_threads = num_threads;
  return RenderImage(
      caster, view.width, view.height, OrthoRays(view),
      [&](const Ray& ray, const RayHit& hit, int) {
        return world.Albedo(hit, ray.FootprintRadiusAt(hit.distance), look);
      },
      options);
}

}  // namespace geoalign
