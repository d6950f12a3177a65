#include "core/umeyama.h"

#include <cmath>

#include <Eigen/Geometry>
#include <Eigen/SVD>

namespace geoalign {
namespace {

template <int D>
bool Degenerate(const Eigen::Matrix<double, D, Eigen::Dynamic>& pts, int min_rank) {
  const Eigen::Matrix<double, D, 1> mean = pts.rowwise().mean();
  const Eigen::Matrix<double, D, Eigen::Dynamic> centred = pts.colwise() - mean;
  Eigen::JacobiSVD<Eigen::Matrix<double, D, D>> svd(centred * centred.transpose());
  const auto& sv = svd.singularValues();
  if (!(sv(0) > 0)) return true;
  return sv(min_rank - 1) < 1e-12 * sv(0);
}

}  // namespace

std::optional<Sim3> EstimateSim3Umeyama(const std::vector<Eigen::Vector3d>& src,
                                        const std::vector<Eigen::Vector3d>& dst,
                                        bool estimate_scale) {
  if (src.size() != dst.size() || src.size() < 3) return std::nullopt;
  Eigen::Matrix3Xd s(3, src.size()), d(3, dst.size());
  for (size_t i = 0; i < src.size(); ++i) {
    s.col(i) = src[i];
    d.col(i) = dst[i];
  }
  if (Degenerate<3>(s, 2) || Degenerate<3>(d, 2)) return std::nullopt;
  const Eigen::Matrix4d m = Eigen::umeyama(s, d, estimate_scale);
  if (!m.allFinite()) return std::nullopt;
  const Eigen::Matrix3d sr = m.topLeftCorner<3, 3>();
  const double scale = std::cbrt(sr.determinant());
  if (!(scale > 0)) return std::nullopt;
  return Sim3(scale, Eigen::Quaterniond(Eigen::Matrix3d(sr / scale)), m.topRightCorner<3, 1>());
}

std::optional<Sim2> EstimateSim2Umeyama(const std::vector<Eigen::Vector2d>& src,
                                        const std::vector<Eigen::Vector2d>& dst,
                                        bool estimate_scale) {
  if (src.size() != dst.size() || src.size() < 2) return std::nullopt;
  Eigen::Matrix2Xd s(2, src.size()), d(2, dst.size());
  for (size_t i = 0; i < src.size(); ++i) {
    s.col(i) = src[i];
    d.col(i) = dst[i];
  }
  if (Degenerate<2>(s, 1) || Degenerate<2>(d, 1)) return std::nullopt;
  const Eigen::Matrix3d m = Eigen::umeyama(s, d, estimate_scale);
  if (!m.allFinite()) return std::nullopt;
  Eigen::Matrix<double, 2, 3> m23 = m.topRows<2>();
  try {
    return Sim2::FromMatrix(m23, 1e-6);
  } catch (const std::invalid_argument&) {
    return std::nullopt;  // a reflection: not a positive similarity
  }
}

}  // namespace geoalign
