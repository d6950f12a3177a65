#include "georef/sh_rotation.h"

#include <cmath>
#include <random>
#include <vector>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "core/scene.h"
#include "georef/apply.h"

namespace geoalign {
namespace {

Eigen::Matrix3d RandomRotation(std::mt19937* rng) {
  std::normal_distribution<double> n(0, 1);
  Eigen::Quaterniond q(n(*rng), n(*rng), n(*rng), n(*rng));
  return q.normalized().toRotationMatrix();
}

Eigen::Vector3d RandomDirection(std::mt19937* rng) {
  std::normal_distribution<double> n(0, 1);
  return Eigen::Vector3d(n(*rng), n(*rng), n(*rng)).normalized();
}

TEST(EvaluateShBasis, MatchesReferenceImplementationTerms) {
  // eval_sh of the reference: degree 1 is -C1*y, +C1*z, -C1*x.
  double y[16];
  EvaluateShBasis(3, Eigen::Vector3d(0, 0, 1), y);
  EXPECT_DOUBLE_EQ(y[0], 0.28209479177387814);
  EXPECT_DOUBLE_EQ(y[2], 0.4886025119029199);
  EXPECT_DOUBLE_EQ(y[1], 0.0);
  EXPECT_DOUBLE_EQ(y[6], 0.31539156525252005 * 2);
  EXPECT_DOUBLE_EQ(y[12], 0.3731763325901154 * 2);
  EvaluateShBasis(1, Eigen::Vector3d(1, 0, 0), y);
  EXPECT_DOUBLE_EQ(y[3], -0.4886025119029199);
  EvaluateShBasis(1, Eigen::Vector3d(0, 1, 0), y);
  EXPECT_DOUBLE_EQ(y[1], -0.4886025119029199);
}

TEST(ShRotation, IdentityIsIdentityAndMatricesAreOrthogonal) {
  const ShRotation id(Eigen::Matrix3d::Identity());
  std::mt19937 rng(3);
  const ShRotation r(RandomRotation(&rng));
  for (int l = 1; l <= 3; ++l) {
    const int n = 2 * l + 1;
    EXPECT_LT((id.per_degree[l] - Eigen::MatrixXd::Identity(n, n)).norm(), 1e-12);
    EXPECT_LT(
        (r.per_degree[l] * r.per_degree[l].transpose() - Eigen::MatrixXd::Identity(n, n)).norm(),
        1e-12);
  }
}

// The property that matters: the rotated coefficients evaluated at d give the
// original colour at R^-1 d, for random rotations, degrees 1-3.
TEST(ShRotation, RotatedShAtDEqualsOriginalAtInverseRotatedD) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> coeff(-1, 1);
  for (int degree = 1; degree <= 3; ++degree) {
    const int k = (degree + 1) * (degree + 1);
    for (int trial = 0; trial < 20; ++trial) {
      const Eigen::Matrix3d rotation = RandomRotation(&rng);
      std::vector<float> sh(k * 3);
      for (float& c : sh) c = coeff(rng);
      std::vector<float> rotated = sh;
      ShRotation(rotation).Apply(degree, rotated.data());
      EXPECT_EQ(rotated[0], sh[0]);  // degree 0 untouched
      for (int i = 0; i < 10; ++i) {
        const Eigen::Vector3d d = RandomDirection(&rng);
        const Eigen::Vector3d got = EvaluateSh(degree, rotated.data(), d);
        const Eigen::Vector3d want = EvaluateSh(degree, sh.data(), rotation.transpose() * d);
        EXPECT_LT((got - want).cwiseAbs().maxCoeff(), 1e-5)
            << "degree " << degree << " trial " << trial;
      }
    }
  }
}

TEST(ShRotation, DegreeOneQuarterTurnAboutZLiteral) {
  // Colour c * x-lobe: in the 3DGS basis the x term is -C1*x * sh[3]. After a
  // +90 degree turn about z the lobe points along +y: -C1*y * sh[1].
  const Eigen::Matrix3d rz =
      Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  std::vector<float> sh(4 * 3, 0.0f);
  sh[3 * 3 + 0] = 1.0f;  // red, k = 3 (x)
  ShRotation(rz).Apply(1, sh.data());
  EXPECT_NEAR(sh[1 * 3 + 0], 1.0f, 1e-6);
  EXPECT_NEAR(sh[3 * 3 + 0], 0.0f, 1e-6);
  EXPECT_NEAR(sh[2 * 3 + 0], 0.0f, 1e-6);
}

Eigen::Matrix3d SplatCovariance(const GaussianSplats& s, size_t i) {
  const float* q = &s.rotations[4 * i];
  const Eigen::Matrix3d r =
      Eigen::Quaterniond(q[0], q[1], q[2], q[3]).normalized().toRotationMatrix();
  const float* ls = &s.log_scales[3 * i];
  const Eigen::Vector3d sc(std::exp(ls[0]), std::exp(ls[1]), std::exp(ls[2]));
  return r * sc.cwiseAbs2().asDiagonal() * r.transpose();
}

TEST(TransformSplats, PositionsCovariancesAndViewDependentColour) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> u(-1, 1);
  GaussianSplats s;
  s.sh_degree = 3;
  s.origin = Eigen::Vector3d(10, 20, 30);
  const int n = 5, k = 16;
  for (int i = 0; i < n; ++i) {
    for (int c = 0; c < 3; ++c) s.positions.push_back(5 * u(rng));
    for (int c = 0; c < k * 3; ++c) s.sh.push_back(u(rng));
    s.opacity_logit.push_back(u(rng));
    for (int c = 0; c < 3; ++c) s.log_scales.push_back(u(rng) - 2);
    Eigen::Quaternionf q(u(rng), u(rng), u(rng), u(rng));
    q.normalize();
    s.rotations.insert(s.rotations.end(), {q.w(), q.x(), q.y(), q.z()});
  }
  const GaussianSplats before = s;
  const Eigen::Matrix3d r = RandomRotation(&rng);
  const Sim3 t(2.5, Eigen::Quaterniond(r), Eigen::Vector3d(500000, 4300000, 2500));
  TransformSplats(t, &s);
  EXPECT_EQ(s.origin, Eigen::Vector3d(std::round((t * before.origin).x()),
                                      std::round((t * before.origin).y()),
                                      std::round((t * before.origin).z())));
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d p0 =
        before.origin + Eigen::Vector3d(before.positions[3 * i], before.positions[3 * i + 1],
                                        before.positions[3 * i + 2]);
    const Eigen::Vector3d p1 =
        s.origin +
        Eigen::Vector3d(s.positions[3 * i], s.positions[3 * i + 1], s.positions[3 * i + 2]);
    EXPECT_LT((p1 - t * p0).norm(), 1e-4);
    const Eigen::Matrix3d cov0 = SplatCovariance(before, i), cov1 = SplatCovariance(s, i);
    EXPECT_LT((cov1 - 2.5 * 2.5 * r * cov0 * r.transpose()).norm(), 1e-5 * cov1.norm());
    EXPECT_EQ(s.opacity_logit[i], before.opacity_logit[i]);
    // Seen from a rotated viewpoint, the rotated splat has the same colour.
    const Eigen::Vector3d view = RandomDirection(&rng);
    const Eigen::Vector3d c1 = EvaluateSh(3, &s.sh[i * k * 3], r * view);
    const Eigen::Vector3d c0 = EvaluateSh(3, &before.sh[i * k * 3], view);
    EXPECT_LT((c1 - c0).cwiseAbs().maxCoeff(), 1e-5);
  }
}

}  // namespace
}  // namespace geoalign
