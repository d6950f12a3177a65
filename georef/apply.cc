#include "georef/apply.h"

#include <cmath>
#include <stdexcept>

#include "georef/sh_rotation.h"

namespace geoalign {

Eigen::Vector3d DefaultTargetOrigin(const Sim3& target_from_source,
                                    const Eigen::Vector3d& source_origin) {
  const Eigen::Vector3d o = target_from_source * source_origin;
  return {std::round(o.x()), std::round(o.y()), std::round(o.z())};
}

namespace {

// p' = T(origin + p) - new_origin, computed as s R p + (T(origin) - new_origin)
// so that nothing large is ever added to a small number in float.
struct Relative {
  Eigen::Matrix3d linear;
  Eigen::Vector3d shift;
  Relative(const Sim3& t, const Eigen::Vector3d& origin, const Eigen::Vector3d& new_origin)
      : linear(t.scale * t.rotation.toRotationMatrix()), shift(t * origin - new_origin) {}
  Eigen::Vector3d operator()(const Eigen::Vector3d& p) const { return linear * p + shift; }
};

}  // namespace

void TransformPointCloud(const Sim3& t, PointCloud* cloud,
                         const std::optional<Eigen::Vector3d>& new_origin) {
  const Eigen::Vector3d origin = new_origin ? *new_origin : DefaultTargetOrigin(t, cloud->origin);
  const Relative rel(t, cloud->origin, origin);
  for (Eigen::Vector3d& p : cloud->positions) p = rel(p);
  const Eigen::Matrix3f r = t.rotation.toRotationMatrix().cast<float>();
  for (Eigen::Vector3f& n : cloud->normals) n = r * n;
  cloud->origin = origin;
}

void TransformMesh(const Sim3& t, TriangleMesh* mesh,
                   const std::optional<Eigen::Vector3d>& new_origin) {
  const Eigen::Vector3d origin = new_origin ? *new_origin : DefaultTargetOrigin(t, mesh->origin);
  const Relative rel(t, mesh->origin, origin);
  for (Eigen::Vector3d& v : mesh->vertices) v = rel(v);
  mesh->origin = origin;
}

Eigen::Vector3d CameraCenter(const PosedImage& image) {
  return image.cam_from_world.Inverse().translation;
}

void TransformPosedImage(const Sim3& t, PosedImage* image) {
  // x_cam = Rc x_w + tc, x_w = (1/s) R^T (x_t - t): scaling the camera frame
  // by s gives the rigid cam_from_target = (Rc R^T, s tc - Rc R^T t).
  const Eigen::Quaterniond rc = image->cam_from_world.rotation;
  const Eigen::Quaterniond r_new = rc * t.rotation.conjugate();
  const Eigen::Vector3d t_new =
      t.scale * image->cam_from_world.translation - (r_new * t.translation);
  image->cam_from_world = Rigid3(r_new, t_new);
}

void TransformPosedImages(const Sim3& t, std::vector<PosedImage>* images) {
  for (PosedImage& im : *images) TransformPosedImage(t, &im);
}

void TransformSplats(const Sim3& t, GaussianSplats* splats,
                     const std::optional<Eigen::Vector3d>& new_origin) {
  const size_t n = splats->size();
  if (splats->positions.size() != 3 * n || splats->log_scales.size() != 3 * n ||
      splats->rotations.size() != 4 * n ||
      splats->sh.size() != n * static_cast<size_t>(splats->NumShCoefficients()) * 3) {
    throw std::invalid_argument("TransformSplats: inconsistent splat arrays");
  }
  const Eigen::Vector3d origin = new_origin ? *new_origin : DefaultTargetOrigin(t, splats->origin);
  const Relative rel(t, splats->origin, origin);
  const float log_s = static_cast<float>(std::log(t.scale));
  const Eigen::Quaterniond r = t.rotation.normalized();
  const int degree = splats->sh_degree;
  const int k_count = splats->NumShCoefficients();
  const ShRotation sh_rotation(r.toRotationMatrix());
  for (size_t i = 0; i < n; ++i) {
    float* p = &splats->positions[3 * i];
    const Eigen::Vector3d q = rel(Eigen::Vector3d(p[0], p[1], p[2]));
    p[0] = static_cast<float>(q.x());
    p[1] = static_cast<float>(q.y());
    p[2] = static_cast<float>(q.z());
    float* ls = &splats->log_scales[3 * i];
    for (int c = 0; c < 3; ++c) ls[c] += log_s;
    float* rot = &splats->rotations[4 * i];
    Eigen::Quaterniond qs(rot[0], rot[1], rot[2], rot[3]);
    if (qs.squaredNorm() > 0) qs.normalize();
    const Eigen::Quaterniond qn = r * qs;
    rot[0] = static_cast<float>(qn.w());
    rot[1] = static_cast<float>(qn.x());
    rot[2] = static_cast<float>(qn.y());
    rot[3] = static_cast<float>(qn.z());
    if (degree > 0) sh_rotation.Apply(degree, &splats->sh[i * k_count * 3]);
  }
  splats->origin = origin;
}

}  // namespace geoalign
