#include "register/similarity_fit.h"

#include <cmath>

#include <ceres/ceres.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "core/estimators.h"
#include "core/ransac.h"

namespace geoalign {

namespace {

void Relabel(const std::vector<Eigen::Vector2d>& src, const std::vector<Eigen::Vector2d>& dst,
             double threshold, SimilarityFit* fit) {
  fit->inlier_mask.assign(src.size(), 0);
  fit->num_inliers = 0;
  double ss = 0;
  for (size_t i = 0; i < src.size(); ++i) {
    const double r = (fit->target_from_source * src[i] - dst[i]).norm();
    if (r <= threshold) {
      fit->inlier_mask[i] = 1;
      ++fit->num_inliers;
      ss += r * r;
    }
  }
  fit->rms_px = fit->num_inliers > 0 ? std::sqrt(ss / fit->num_inliers) : 0;
}

struct SimilarityResidual {
  SimilarityResidual(const Eigen::Vector2d& s, const Eigen::Vector2d& t) : src(s), dst(t) {}
  template <typename T>
  bool operator()(const T* const p, T* r) const {
    // p = (a, b, tx, ty): x' = a x - b y + tx, y' = b x + a y + ty.
    r[0] = p[0] * T(src.x()) - p[1] * T(src.y()) + p[2] - T(dst.x());
    r[1] = p[1] * T(src.x()) + p[0] * T(src.y()) + p[3] - T(dst.y());
    return true;
  }
  Eigen::Vector2d src, dst;
};

struct RigidResidual {
  RigidResidual(const Eigen::Vector2d& s, const Eigen::Vector2d& t, double sc)
      : src(s), dst(t), scale(sc) {}
  template <typename T>
  bool operator()(const T* const p, T* r) const {
    // p = (angle, tx, ty), fixed scale.
    const T c = T(scale) * cos(p[0]), s = T(scale) * sin(p[0]);
    r[0] = c * T(src.x()) - s * T(src.y()) + p[1] - T(dst.x());
    r[1] = s * T(src.x()) + c * T(src.y()) + p[2] - T(dst.y());
    return true;
  }
  Eigen::Vector2d src, dst;
  double scale;
};

bool SolveHuber(const std::vector<Eigen::Vector2d>& src, const std::vector<Eigen::Vector2d>& dst,
                const std::vector<char>* use, double huber_px, bool fix_scale, Sim2* model) {
  ceres::Problem problem;
  const Eigen::Matrix2d lin = model->LinearPart();
  double p4[4] = {lin(0, 0), lin(1, 0), model->translation.x(), model->translation.y()};
  double p3[3] = {model->angle_rad, model->translation.x(), model->translation.y()};
  int n = 0;
  for (size_t i = 0; i < src.size(); ++i) {
    if (use && !(*use)[i]) continue;
    ++n;
    if (fix_scale) {
      problem.AddResidualBlock(new ceres::AutoDiffCostFunction<RigidResidual, 2, 3>(
                                   new RigidResidual(src[i], dst[i], model->scale)),
                               new ceres::HuberLoss(huber_px), p3);
    } else {
      problem.AddResidualBlock(new ceres::AutoDiffCostFunction<SimilarityResidual, 2, 4>(
                                   new SimilarityResidual(src[i], dst[i])),
                               new ceres::HuberLoss(huber_px), p4);
    }
  }
  if (n < 2) return false;
  ceres::Solver::Options options;
  options.linear_solver_type = ceres::DENSE_QR;
  options.max_num_iterations = 50;
  options.num_threads = 1;
  options.logging_type = ceres::SILENT;
  options.minimizer_progress_to_stdout = false;
  ceres::Solver::Summary summary;
  ceres::Solve(options, &problem, &summary);
  if (!summary.IsSolutionUsable()) return false;
  if (fix_scale) {
    *model = Sim2(model->scale, WrapAngleRad(p3[0]), Eigen::Vector2d(p3[1], p3[2]));
  } else {
    const double s = std::hypot(p4[0], p4[1]);
    if (!(s > 0) || !std::isfinite(s)) return false;
    *model = Sim2(s, std::atan2(p4[1], p4[0]), Eigen::Vector2d(p4[2], p4[3]));
  }
  return true;
}

}  // namespace

SimilarityFit FitSimilarityRansac(const std::vector<Eigen::Vector2d>& source,
                                  const std::vector<Eigen::Vector2d>& target, double threshold_px,
                                  int max_trials, uint64_t seed) {
  SimilarityFit fit;
  if (source.size() < 3 || source.size() != target.size()) return fit;
  std::vector<cv::Point2f> a, b;
  a.reserve(source.size());
  b.reserve(source.size());
  for (size_t i = 0; i < source.size(); ++i) {
    a.emplace_back(static_cast<float>(source[i].x()), static_cast<float>(source[i].y()));
    b.emplace_back(static_cast<float>(target[i].x()), static_cast<float>(target[i].y()));
  }
  cv::theRNG().state = seed;
  cv::Mat inliers;
  cv::Mat m =
      cv::estimateAffinePartial2D(a, b, inliers, cv::RANSAC, threshold_px, max_trials, 0.999, 10);
  if (m.empty()) return fit;
  Eigen::Matrix<double, 2, 3> e;
  for (int r = 0; r < 2; ++r)
    for (int c = 0; c < 3; ++c) e(r, c) = m.at<double>(r, c);
  const double s = std::hypot(e(0, 0), e(1, 0));
  if (!(s > 1e-9) || !std::isfinite(s)) return fit;
  fit.target_from_source = Sim2(s, std::atan2(e(1, 0), e(0, 0)), e.col(2));
  Relabel(source, target, threshold_px, &fit);
  // Least-squares refit on the inliers while the set grows.
  if (fit.num_inliers >= 3) {
    RansacRefitOptions refit;
    refit.max_iterations = 3;
    RansacRefit(Sim2Estimator(), source, target, threshold_px, refit, &fit.target_from_source,
                &fit.inlier_mask, fit.num_inliers);
    Relabel(source, target, threshold_px, &fit);
  }
  fit.success = fit.num_inliers >= 3;
  return fit;
}

SimilarityFit RelabelSimilarity(const std::vector<Eigen::Vector2d>& source,
                                const std::vector<Eigen::Vector2d>& target,
                                const Sim2& target_from_source, double threshold_px) {
  SimilarityFit fit;
  fit.target_from_source = target_from_source;
  Relabel(source, target, threshold_px, &fit);
  fit.success = fit.num_inliers >= 3;
  return fit;
}

bool RefineSimilarityCeres(const std::vector<Eigen::Vector2d>& source,
                           const std::vector<Eigen::Vector2d>& target, double huber_px,
                           double threshold_px, SimilarityFit* fit) {
  if (!fit->success) return false;
  Sim2 model = fit->target_from_source;
  if (!SolveHuber(source, target, &fit->inlier_mask, huber_px, false, &model)) return false;
  SimilarityFit trial = *fit;
  trial.target_from_source = model;
  Relabel(source, target, threshold_px, &trial);
  if (trial.num_inliers < 3) return false;
  *fit = trial;
  return true;
}

SimilarityFit FitSimilarityHuber(const std::vector<Eigen::Vector2d>& source,
                                 const std::vector<Eigen::Vector2d>& target, const Sim2& initial,
                                 double huber_px, double threshold_px, bool fix_scale) {
  SimilarityFit fit;
  fit.target_from_source = initial;
  Sim2 model = initial;
  if (!SolveHuber(source, target, nullptr, huber_px, fix_scale, &model)) return fit;
  fit.target_from_source = model;
  Relabel(source, target, threshold_px, &fit);
  fit.success = fit.num_inliers >= 3;
  return fit;
}

SimilarityUncertainty PropagateSimilarityCovariance(const Eigen::Matrix4d& covariance,
                                                    const Sim2& model,
                                                    const Eigen::Vector2d& source_point) {
  SimilarityUncertainty u;
  const Eigen::Matrix2d A = model.LinearPart();
  const double a = A(0, 0), b = A(1, 0), s2 = a * a + b * b;
  if (!(s2 > 0) || !covariance.allFinite()) return u;
  const double x = source_point.x(), y = source_point.y();
  Eigen::Matrix<double, 2, 4> jp;
  jp << x, -y, 1, 0, y, x, 0, 1;
  const Eigen::Matrix2d cp = jp * covariance * jp.transpose();
  Eigen::Matrix<double, 1, 4> js, jr;
  js << a / std::sqrt(s2), b / std::sqrt(s2), 0, 0;
  jr << -b / s2, a / s2, 0, 0;
  u.point_sigma_px = std::sqrt(std::max(0.0, 0.5 * cp.trace()));
  u.scale_sigma_rel =
      std::sqrt(std::max(0.0, (js * covariance * js.transpose())(0, 0))) / std::sqrt(s2);
  u.rotation_sigma_deg =
      std::sqrt(std::max(0.0, (jr * covariance * jr.transpose())(0, 0))) * 180.0 / M_PI;
  u.success = true;
  return u;
}

bool SimilarityFitCovariance(const std::vector<Eigen::Vector2d>& source,
                             const std::vector<Eigen::Vector2d>& target, const Sim2& model,
                             Eigen::Matrix4d* covariance) {
  const size_t n = std::min(source.size(), target.size());
  if (n < 3) return false;
  const Eigen::Matrix2d A = model.LinearPart();
  double p[4] = {A(0, 0), A(1, 0), model.translation.x(), model.translation.y()};
  ceres::Problem problem;
  double rss = 0;
  for (size_t i = 0; i < n; ++i) {
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<SimilarityResidual, 2, 4>(
                                 new SimilarityResidual(source[i], target[i])),
                             nullptr, p);
    rss += (model * source[i] - target[i]).squaredNorm();
  }
  ceres::Covariance::Options co;
  co.algorithm_type = ceres::DENSE_SVD;
  ceres::Covariance cov(co);
  const std::vector<std::pair<const double*, const double*>> blocks = {{p, p}};
  if (!cov.Compute(blocks, &problem)) return false;
  Eigen::Matrix<double, 4, 4, Eigen::RowMajor> c;
  if (!cov.GetCovarianceBlock(p, p, c.data())) return false;
  // Ceres' covariance is (J^T J)^-1 (unit residual variance): scaled by the
  // residuals' variance, 2n observations less the 4 parameters.
  *covariance = c * (rss / static_cast<double>(2 * n - 4));
  return covariance->allFinite();
}

}  // namespace geoalign
