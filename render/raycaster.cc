#include "render/raycaster.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <mutex>
#include <stdexcept>

#include <embree3/rtcore.h>

#include "core/parallel.h"

namespace geoalign {

bool HeightGrid::IsValid(std::string* error) const {
  auto fail = [&](const std::string& m) {
    if (error) *error = m;
    return false;
  };
  if (cols < 2 || rows < 2) return fail("height grid needs at least 2 x 2 samples");
  if (!(spacing > 0) || !std::isfinite(spacing)) return fail("height grid spacing must be > 0");
  if (heights.size() != static_cast<size_t>(cols) * rows) {
    return fail("height grid has " + std::to_string(heights.size()) + " heights, expected " +
                std::to_string(static_cast<size_t>(cols) * rows));
  }
  return true;
}

double HeightGrid::HeightAt(double x, double y) const {
  const double fc = std::clamp((x - origin_x) / spacing, 0.0, cols - 1.0);
  const double fr = std::clamp((y - origin_y) / spacing, 0.0, rows - 1.0);
  const int c0 = std::min(static_cast<int>(fc), cols - 2);
  const int r0 = std::min(static_cast<int>(fr), rows - 2);
  const double ac = fc - c0, ar = fr - r0;
  return (1 - ar) * ((1 - ac) * Height(c0, r0) + ac * Height(c0 + 1, r0)) +
         ar * ((1 - ac) * Height(c0, r0 + 1) + ac * Height(c0 + 1, r0 + 1));
}

void MeshFromHeightGrid(const HeightGrid& grid, TriangleMesh* mesh, MeshAttributes* attributes) {
  std::string error;
  if (!grid.IsValid(&error)) throw std::invalid_argument(error);
  mesh->origin = Eigen::Vector3d(grid.origin_x, grid.origin_y, 0.0);
  mesh->vertices.clear();
  mesh->faces.clear();
  mesh->colors.clear();
  const int cols = grid.cols, rows = grid.rows;
  mesh->vertices.reserve(static_cast<size_t>(cols) * rows);
  attributes->uvs.clear();
  attributes->normals.clear();
  attributes->face_materials.clear();
  attributes->uvs.reserve(mesh->vertices.capacity());
  attributes->normals.reserve(mesh->vertices.capacity());
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < cols; ++c) {
      mesh->vertices.emplace_back(c * grid.spacing, r * grid.spacing, grid.Height(c, r));
      attributes->uvs.emplace_back(static_cast<float>(c) / (cols - 1),
                                   static_cast<float>(r) / (rows - 1));
      const int cl = std::max(c - 1, 0), cr = std::min(c + 1, cols - 1);
      const int rd = std::max(r - 1, 0), ru = std::min(r + 1, rows - 1);
      const double dzdx = (grid.Height(cr, r) - grid.Height(cl, r)) / ((cr - cl) * grid.spacing);
      const double dzdy = (grid.Height(c, ru) - grid.Height(c, rd)) / ((ru - rd) * grid.spacing);
      attributes->normals.push_back(Eigen::Vector3f(-dzdx, -dzdy, 1.0f).normalized());
    }
  }
  mesh->faces.reserve(static_cast<size_t>(cols - 1) * (rows - 1) * 2);
  for (int r = 0; r + 1 < rows; ++r) {
    for (int c = 0; c + 1 < cols; ++c) {
      const int i00 = r * cols + c, i10 = i00 + 1, i01 = i00 + cols, i11 = i01 + 1;
      mesh->faces.emplace_back(i00, i10, i11);  // counter-clockwise seen from +z
      mesh->faces.emplace_back(i00, i11, i01);
    }
  }
}

namespace {

struct GeometryData {
  std::vector<Eigen::Vector2f> uvs;
  std::vector<Eigen::Vector3f> normals;
  std::vector<Eigen::Vector3i> faces;
  std::vector<int32_t> face_materials;
  int default_material = 0;
};

void ErrorCallback(void* user, RTCError code, const char* str) {
  auto* message = static_cast<std::string*>(user);
  if (message->empty()) {
    *message = std::string("embree error ") + std::to_string(static_cast<int>(code)) + ": " +
               (str ? str : "");
  }
}

}  // namespace

struct RayCaster::Impl {
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  bool committed = false;
  bool has_origin = false;
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  std::vector<GeometryData> geometries;
  size_t num_triangles = 0;
  Eigen::Vector3d bounds_min = Eigen::Vector3d::Zero(), bounds_max = Eigen::Vector3d::Zero();
  std::string error;

  void ThrowOnError() {
    if (!error.empty()) {
      const std::string m = error;
      error.clear();
      throw std::runtime_error(m);
    }
  }
  void RequireCommitted() const {
    if (!committed) throw std::logic_error("RayCaster: query before Commit()");
  }

  void ToEmbree(const Ray& ray, RTCRay* r) const {
    const Eigen::Vector3d o = ray.origin - origin;
    r->org_x = static_cast<float>(o.x());
    r->org_y = static_cast<float>(o.y());
    r->org_z = static_cast<float>(o.z());
    r->dir_x = static_cast<float>(ray.direction.x());
    r->dir_y = static_cast<float>(ray.direction.y());
    r->dir_z = static_cast<float>(ray.direction.z());
    r->tnear = static_cast<float>(std::max(0.0, ray.t_near));
    r->tfar = std::isfinite(ray.t_far) ? static_cast<float>(ray.t_far)
                                       : std::numeric_limits<float>::infinity();
    r->time = 0.0f;
    r->mask = 0xFFFFFFFFu;
    r->id = 0;
    r->flags = 0;
  }
  // The same, the hit not found yet.
  void ToEmbree(const Ray& ray, RTCRayHit* rh) const {
    ToEmbree(ray, &rh->ray);
    rh->hit.geomID = RTC_INVALID_GEOMETRY_ID;
    rh->hit.primID = RTC_INVALID_GEOMETRY_ID;
    rh->hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
  }
};

namespace {

// A context for a stream of rays Embree may treat as coherent (packets).
RTCIntersectContext CoherentContext() {
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
  return context;
}

}  // namespace

RayCaster::RayCaster() : impl_(std::make_unique<Impl>()) {
  impl_->device = rtcNewDevice(nullptr);
  if (!impl_->device) {
    throw std::runtime_error("embree: cannot create a device (error " +
                             std::to_string(static_cast<int>(rtcGetDeviceError(nullptr))) + ")");
  }
  rtcSetDeviceErrorFunction(impl_->device, ErrorCallback, &impl_->error);
  impl_->scene = rtcNewScene(impl_->device);
  rtcSetSceneBuildQuality(impl_->scene, RTC_BUILD_QUALITY_HIGH);
  rtcSetSceneFlags(impl_->scene, RTC_SCENE_FLAG_ROBUST);
  impl_->ThrowOnError();
}

RayCaster::~RayCaster() {
  if (impl_->scene) rtcReleaseScene(impl_->scene);
  if (impl_->device) rtcReleaseDevice(impl_->device);
}

int RayCaster::AddMesh(const TriangleMesh& mesh, const MeshAttributes& attributes) {
  if (impl_->committed) throw std::logic_error("RayCaster: AddMesh after Commit()");
  const size_t nv = mesh.vertices.size(), nf = mesh.faces.size();
  if (!attributes.uvs.empty() && attributes.uvs.size() != nv) {
    throw std::invalid_argument("mesh uvs: one per vertex expected");
  }
  if (!attributes.normals.empty() && attributes.normals.size() != nv) {
    throw std::invalid_argument("mesh normals: one per vertex expected");
  }
  if (!attributes.face_materials.empty() && attributes.face_materials.size() != nf) {
    throw std::invalid_argument("mesh face materials: one per face expected");
  }
  for (const auto& f : mesh.faces) {
    for (int k = 0; k < 3; ++k) {
      if (f[k] < 0 || static_cast<size_t>(f[k]) >= nv) {
        throw std::invalid_argument("mesh face index out of range");
      }
    }
  }
  if (!impl_->has_origin) {
    impl_->origin = mesh.origin;
    impl_->has_origin = true;
  }
  const Eigen::Vector3d offset = mesh.origin - impl_->origin;

  RTCGeometry geom = rtcNewGeometry(impl_->device, RTC_GEOMETRY_TYPE_TRIANGLE);
  auto* vb = static_cast<float*>(rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0,
                                                         RTC_FORMAT_FLOAT3, 3 * sizeof(float),
                                                         std::max<size_t>(nv, 1)));
  auto* ib = static_cast<uint32_t*>(rtcSetNewGeometryBuffer(
      geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(uint32_t), nf));
  impl_->ThrowOnError();
  for (size_t i = 0; i < nv; ++i) {
    const Eigen::Vector3d v = mesh.vertices[i] + offset;
    vb[3 * i + 0] = static_cast<float>(v.x());
    vb[3 * i + 1] = static_cast<float>(v.y());
    vb[3 * i + 2] = static_cast<float>(v.z());
  }
  for (size_t i = 0; i < nf; ++i) {
    for (int k = 0; k < 3; ++k) ib[3 * i + k] = static_cast<uint32_t>(mesh.faces[i][k]);
  }
  rtcCommitGeometry(geom);
  const unsigned id = rtcAttachGeometry(impl_->scene, geom);
  rtcReleaseGeometry(geom);
  impl_->ThrowOnError();
  if (id != impl_->geometries.size()) throw std::logic_error("embree geometry ids out of order");

  GeometryData data;
  data.uvs = attributes.uvs;
  data.normals = attributes.normals;
  data.faces = mesh.faces;
  data.face_materials = attributes.face_materials;
  data.default_material = attributes.default_material;
  impl_->geometries.push_back(std::move(data));
  impl_->num_triangles += nf;
  return static_cast<int>(id);
}

int RayCaster::AddHeightGrid(const HeightGrid& grid, int material_id) {
  TriangleMesh mesh;
  MeshAttributes attributes;
  MeshFromHeightGrid(grid, &mesh, &attributes);
  attributes.default_material = material_id;
  return AddMesh(mesh, attributes);
}

void RayCaster::Commit() {
  rtcCommitScene(impl_->scene);
  impl_->ThrowOnError();
  RTCBounds b;
  rtcGetSceneBounds(impl_->scene, &b);
  impl_->bounds_min = impl_->origin + Eigen::Vector3d(b.lower_x, b.lower_y, b.lower_z);
  impl_->bounds_max = impl_->origin + Eigen::Vector3d(b.upper_x, b.upper_y, b.upper_z);
  impl_->committed = true;
}

RayHit RayCaster::Intersect(const Ray& ray) const {
  impl_->RequireCommitted();
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  RTCRayHit rh;
  impl_->ToEmbree(ray, &rh);
  rtcIntersect1(impl_->scene, &context, &rh);

  RayHit hit;
  if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return hit;
  hit.hit = true;
  hit.distance = rh.ray.tfar;
  hit.position = ray.At(hit.distance);
  hit.geometry_id = static_cast<int>(rh.hit.geomID);
  hit.primitive_id = static_cast<int>(rh.hit.primID);
  hit.barycentric = Eigen::Vector2f(rh.hit.u, rh.hit.v);
  const GeometryData& g = impl_->geometries[rh.hit.geomID];
  hit.material_id = g.face_materials.empty() ? g.default_material : g.face_materials[rh.hit.primID];

  const Eigen::Vector3f dir = ray.direction.cast<float>();
  Eigen::Vector3f ng(rh.hit.Ng_x, rh.hit.Ng_y, rh.hit.Ng_z);
  ng.normalize();
  if (ng.dot(dir) > 0) ng = -ng;
  hit.geometric_normal = ng;
  const Eigen::Vector3i& f = g.faces[rh.hit.primID];
  const float w0 = 1.0f - rh.hit.u - rh.hit.v, w1 = rh.hit.u, w2 = rh.hit.v;
  if (!g.normals.empty()) {
    Eigen::Vector3f n = w0 * g.normals[f[0]] + w1 * g.normals[f[1]] + w2 * g.normals[f[2]];
    const float len = n.norm();
    n = len > 0 ? Eigen::Vector3f(n / len) : ng;
    if (n.dot(dir) > 0) n = -n;
    hit.normal = n;
  } else {
    hit.normal = ng;
  }
  if (!g.uvs.empty()) hit.uv = w0 * g.uvs[f[0]] + w1 * g.uvs[f[1]] + w2 * g.uvs[f[2]];
  return hit;
}

bool RayCaster::Occluded(const Ray& ray) const {
  impl_->RequireCommitted();
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  RTCRay r;
  impl_->ToEmbree(ray, &r);
  rtcOccluded1(impl_->scene, &context, &r);
  return r.tfar < 0.0f;  // Embree sets tfar to -inf on occlusion
}

void RayCaster::OccludedMany(const Ray* rays, int n, bool* occluded) const {
  impl_->RequireCommitted();
  if (n <= 0) return;
  RTCIntersectContext context = CoherentContext();
  thread_local std::vector<RTCRay> stream;
  stream.resize(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) impl_->ToEmbree(rays[i], &stream[i]);
  rtcOccluded1M(impl_->scene, &context, stream.data(), static_cast<unsigned>(n), sizeof(RTCRay));
  for (int i = 0; i < n; ++i) occluded[i] = stream[i].tfar < 0.0f;
}

void RayCaster::HitDistances(const Ray* rays, int n, float* distance) const {
  impl_->RequireCommitted();
  if (n <= 0) return;
  RTCIntersectContext context = CoherentContext();
  thread_local std::vector<RTCRayHit> stream;
  stream.resize(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) impl_->ToEmbree(rays[i], &stream[i]);
  rtcIntersect1M(impl_->scene, &context, stream.data(), static_cast<unsigned>(n),
                 sizeof(RTCRayHit));
  for (int i = 0; i < n; ++i) {
    distance[i] = stream[i].hit.geomID == RTC_INVALID_GEOMETRY_ID
                      ? std::numeric_limits<float>::infinity()
                      : stream[i].ray.tfar;
  }
}

int RayCaster::NumGeometries() const { return static_cast<int>(impl_->geometries.size()); }
size_t RayCaster::NumTriangles() const { return impl_->num_triangles; }
Eigen::Vector3d RayCaster::BoundsMin() const { return impl_->bounds_min; }
Eigen::Vector3d RayCaster::BoundsMax() const { return impl_->bounds_max; }

// --- Rendering --------------------------------------------------------------

bool RenderOptions::IsValid(std::string* error) const {
  if (tile_size < 1) {
    if (error) *error = "tile_size must be >= 1";
    return false;
  }
  if (samples_per_axis < 1 || samples_per_axis > 16) {
    if (error) *error = "samples_per_axis must be in 1..16";
    return false;
  }
  return true;
}

namespace {

uint8_t ToByte(float v) {
  return static_cast<uint8_t>(std::lround(std::clamp(v, 0.0f, 1.0f) * 255.0f));
}

template <typename TileFn>
void ForEachTile(int width, int height, int tile, int num_threads, const TileFn& fn) {
  const int tiles_x = (width + tile - 1) / tile, tiles_y = (height + tile - 1) / tile;
  ParallelFor(
      0, static_cast<int64_t>(tiles_x) * tiles_y,
      [&](int64_t index, int thread_index) {
        const int tx = static_cast<int>(index % tiles_x), ty = static_cast<int>(index / tiles_x);
        const int x0 = tx * tile, y0 = ty * tile;
        fn(x0, y0, std::min(x0 + tile, width), std::min(y0 + tile, height), thread_index);
      },
      num_threads, 4);
}

}  // namespace

ImageU8 RenderImage(const RayCaster& caster, int width, int height, const RayGenerator& rays,
                    const PixelShader& shader, const RenderOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument("RenderOptions: " + error);
  if (width <= 0 || height <= 0) throw std::invalid_argument("RenderImage: empty image size");
  ImageU8 image(width, height, 3);
  const int n = options.samples_per_axis;
  const float inv = 1.0f / static_cast<float>(n * n);
  ForEachTile(width, height, options.tile_size, options.num_threads,
              [&](int x0, int y0, int x1, int y1, int thread_index) {
                Ray ray;
                for (int y = y0; y < y1; ++y) {
                  for (int x = x0; x < x1; ++x) {
                    Eigen::Vector3f sum = Eigen::Vector3f::Zero();
                    for (int sy = 0; sy < n; ++sy) {
                      for (int sx = 0; sx < n; ++sx) {
                        const double px = x + (sx + 0.5) / n - 0.5;
                        const double py = y + (sy + 0.5) / n - 0.5;
                        if (!rays(px, py, &ray)) {
                          sum += options.background;
                          continue;
                        }
                        if (n > 1) {
                          ray.cone_radius /= n;
                          ray.cone_spread /= n;
                        }
                        const RayHit hit = caster.Intersect(ray);
                        sum += shader(ray, hit, thread_index);
                      }
                    }
                    uint8_t* p = image.Pixel(x, y);
                    for (int c = 0; c < 3; ++c) p[c] = ToByte(sum[c] * inv);
                  }
                }
              });
  return image;
}

int64_t CastImageRays(const RayCaster& caster, int width, int height, const RayGenerator& rays,
                      int num_threads) {
  std::atomic<int64_t> hits{0};
  ForEachTile(width, height, 16, num_threads, [&](int x0, int y0, int x1, int y1, int) {
    Ray ray;
    int64_t local = 0;
    for (int y = y0; y < y1; ++y) {
      for (int x = x0; x < x1; ++x) {
        if (rays(x, y, &ray) && caster.Intersect(ray).hit) ++local;
      }
    }
    hits += local;
  });
  return hits.load();
}

RayGenerator PinholeRays(const Camera& camera, const Rigid3& cam_from_world) {
  std::string error;
  if (!camera.IsValid(&error)) throw std::invalid_argument("PinholeRays: " + error);
  const Eigen::Matrix3d world_from_cam_r = cam_from_world.rotation.toRotationMatrix().transpose();
  const Eigen::Vector3d center = -(world_from_cam_r * cam_from_world.translation);
  const double spread = 0.5 / std::max(camera.FocalX(), camera.FocalY());
  const bool distorted =
      !(camera.model == CameraModelId::kSimplePinhole || camera.model == CameraModelId::kPinhole);
  const double fx = camera.FocalX(), fy = camera.FocalY();
  const double cx = camera.PrincipalX(), cy = camera.PrincipalY();
  return [camera, world_from_cam_r, center, spread, distorted, fx, fy, cx, cy](double x, double y,
                                                                               Ray* ray) {
    Eigen::Vector3d d_cam;
    if (distorted) {
      d_cam = CamFromImg(camera, ColmapFromPixel(Eigen::Vector2d(x, y)));
    } else {  // CamFromImg without the distortion call
      d_cam = Eigen::Vector3d((x + 0.5 - cx) / fx, (y + 0.5 - cy) / fy, 1.0);
    }
    if (!d_cam.allFinite()) return false;
    const double norm = d_cam.norm();
    ray->origin = center;
    ray->direction = world_from_cam_r * (d_cam / norm);
    ray->t_near = 0.0;
    ray->t_far = std::numeric_limits<double>::infinity();
    ray->cone_radius = 0.0;
    ray->cone_spread = spread / norm;  // pixel footprint shrinks off-axis per unit distance
    return true;
  };
}

bool OrthoView::IsValid(std::string* error) const {
  std::string why;
  if (!NadirView::IsValid(&why)) {
    if (error) *error = "ortho view: " + why;
    return false;
  }
  if (!(direction.z() < 0)) {
    if (error) *error = "ortho view direction must point down (z < 0)";
    return false;
  }
  return true;
}

RayGenerator OrthoRays(const OrthoView& view) {
  std::string error;
  if (!view.IsValid(&error)) throw std::invalid_argument("OrthoRays: " + error);
  const Eigen::Vector3d dir = view.direction.normalized();
  return [view, dir](double j, double i, Ray* ray) {
    const Eigen::Vector2d xy = view.WorldFromPixel(j, i);
    if (view.aim_z) {
      const Eigen::Vector3d target(xy.x(), xy.y(), view.aim_z(xy.x(), xy.y()));
      const double length = (view.z_top - target.z()) / -dir.z();
      ray->origin = target - length * dir;
    } else {
      ray->origin = Eigen::Vector3d(xy.x(), xy.y(), view.z_top);
    }
    ray->direction = dir;
    ray->t_near = 0.0;
    ray->t_far = std::numeric_limits<double>::infinity();
    ray->cone_radius = 0.5 * view.gsd;
    ray->cone_spread = 0.0;
    return true;
  };
}

}  // namespace geoalign
