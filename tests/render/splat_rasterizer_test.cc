#include "render/splat_rasterizer.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <random>

#include <gtest/gtest.h>

#include "render/points_to_splats.h"
#include "render/view.h"

namespace geoalign {
namespace {

// ---------------------------------------------------------------------------
// An independent, slow reference of contract.md's formulas: float64, every
// Gaussian at every pixel, one global depth order, no tiles, no bounding boxes.

struct RefSplat {
  double u, v;        // mean in pixels
  double ia, ib, ic;  // inverse 2D covariance
  double opacity;
  double rgb[3];
  double depth;
  size_t index;
};

// Real SH basis of the 3DGS reference (written out from its formulas).
void RefShBasis(double x, double y, double z, double* b) {
  b[0] = 0.28209479177387814;
  b[1] = -0.4886025119029199 * y;
  b[2] = 0.4886025119029199 * z;
  b[3] = -0.4886025119029199 * x;
  b[4] = 1.0925484305920792 * x * y;
  b[5] = -1.0925484305920792 * y * z;
  b[6] = 0.31539156525252005 * (2 * z * z - x * x - y * y);
  b[7] = -1.0925484305920792 * x * z;
  b[8] = 0.5462742152960396 * (x * x - y * y);
  b[9] = -0.5900435899266435 * y * (3 * x * x - y * y);
  b[10] = 2.890611442640554 * x * y * z;
  b[11] = -0.4570457994644658 * y * (4 * z * z - x * x - y * y);
  b[12] = 0.3731763325901154 * z * (2 * z * z - 3 * x * x - 3 * y * y);
  b[13] = -0.4570457994644658 * x * (4 * z * z - x * x - y * y);
  b[14] = 1.445305721320277 * z * (x * x - y * y);
  b[15] = -0.5900435899266435 * x * (x * x - 3 * y * y);
}

// 3D covariance from log scales and a (w, x, y, z) quaternion, by hand.
void RefCov3(const float* ls, const float* q, double cov[3][3]) {
  double w = q[0], x = q[1], y = q[2], z = q[3];
  const double nq = std::sqrt(w * w + x * x + y * y + z * z);
  w /= nq;
  x /= nq;
  y /= nq;
  z /= nq;
  const double r[3][3] = {{1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)},
                          {2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)},
                          {2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)}};
  const double s2[3] = {std::exp(2.0 * ls[0]), std::exp(2.0 * ls[1]), std::exp(2.0 * ls[2])};
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      cov[i][j] = 0;
      for (int k = 0; k < 3; ++k) cov[i][j] += r[i][k] * s2[k] * r[j][k];
    }
  }
}

// Projection Jacobian rows (2x3, world to pixels) and mean; false = culled.
using RefProjector = std::function<bool(const double p[3], double* u, double* v, double* depth,
                                        double jac[2][3], double dir[3])>;

RefProjector RefNadir(const NadirView& view) {
  return [view](const double p[3], double* u, double* v, double* depth, double jac[2][3],
                double dir[3]) {
    const double x0 = view.center.x() - view.width * view.gsd / 2;
    const double y0 = view.center.y() + view.height * view.gsd / 2;
    // x = x0 + (j + 0.5) G  =>  j = (x - x0) / G - 0.5.
    *u = (p[0] - x0) / view.gsd - 0.5;
    *v = (y0 - p[1]) / view.gsd - 0.5;
    *depth = -p[2];
    const double g = 1.0 / view.gsd;
    const double j[2][3] = {{g, 0, 0}, {0, -g, 0}};
    std::copy(&j[0][0], &j[0][0] + 6, &jac[0][0]);
    dir[0] = 0;
    dir[1] = 0;
    dir[2] = -1;
    return true;
  };
}

// Straight-down pinhole at (cx_w, cy_w, h): camera x = +X, y = -Y, z = -Z.
RefProjector RefPinholeDown(double f, int w, int h_px, double cam_x, double cam_y, double cam_z) {
  return
      [=](const double p[3], double* u, double* v, double* depth, double jac[2][3], double dir[3]) {
        const double t[3] = {p[0] - cam_x, -(p[1] - cam_y), -(p[2] - cam_z)};
        if (t[2] <= 0.2) return false;
        *u = f * t[0] / t[2] + w / 2.0 - 0.5;
        *v = f * t[1] / t[2] + h_px / 2.0 - 0.5;
        *depth = t[2];
        const double limx = 1.3 * w / (2 * f), limy = 1.3 * h_px / (2 * f);
        const double tx = std::clamp(t[0] / t[2], -limx, limx) * t[2];
        const double ty = std::clamp(t[1] / t[2], -limy, limy) * t[2];
        // J (camera) times W = diag(1, -1, -1).
        const double jc[2][3] = {{f / t[2], 0, -f * tx / (t[2] * t[2])},
                                 {0, f / t[2], -f * ty / (t[2] * t[2])}};
        for (int r = 0; r < 2; ++r) {
          jac[r][0] = jc[r][0];
          jac[r][1] = -jc[r][1];
          jac[r][2] = -jc[r][2];
        }
        const double d[3] = {p[0] - cam_x, p[1] - cam_y, p[2] - cam_z};
        const double n = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
        for (int k = 0; k < 3; ++k) dir[k] = d[k] / n;
        return true;
      };
}

std::vector<double> RefRender(const GaussianSplats& s, const RefProjector& project, int width,
                              int height, const double bg[3]) {
  const int k = s.NumShCoefficients();
  std::vector<RefSplat> refs;
  for (size_t i = 0; i < s.size(); ++i) {
    const double p[3] = {s.positions[3 * i], s.positions[3 * i + 1], s.positions[3 * i + 2]};
    RefSplat r;
    double jac[2][3], dir[3];
    if (!project(p, &r.u, &r.v, &r.depth, jac, dir)) continue;
    double cov[3][3];
    RefCov3(&s.log_scales[3 * i], &s.rotations[4 * i], cov);
    double c2[2][2] = {{0, 0}, {0, 0}};
    for (int a = 0; a < 2; ++a) {
      for (int b = 0; b < 2; ++b) {
        for (int m = 0; m < 3; ++m) {
          for (int n = 0; n < 3; ++n) c2[a][b] += jac[a][m] * cov[m][n] * jac[b][n];
        }
      }
    }
    c2[0][0] += 0.3;
    c2[1][1] += 0.3;
    const double det = c2[0][0] * c2[1][1] - c2[0][1] * c2[1][0];
    r.ia = c2[1][1] / det;
    r.ib = -c2[0][1] / det;
    r.ic = c2[0][0] / det;
    r.opacity = 1.0 / (1.0 + std::exp(-static_cast<double>(s.opacity_logit[i])));
    double basis[16];
    RefShBasis(dir[0], dir[1], dir[2], basis);
    for (int c = 0; c < 3; ++c) {
      double v = 0.5;
      for (int j = 0; j < k; ++j) v += basis[j] * s.sh[(i * k + j) * 3 + c];
      r.rgb[c] = std::max(0.0, v);
    }
    // Depth order as the rasterizer's float keys see it (ties by index).
    r.depth = static_cast<float>(r.depth);
    r.index = i;
    refs.push_back(r);
  }
  std::sort(refs.begin(), refs.end(), [](const RefSplat& a, const RefSplat& b) {
    return a.depth != b.depth ? a.depth < b.depth : a.index < b.index;
  });
  std::vector<double> img(static_cast<size_t>(width) * height * 4);
  for (int i = 0; i < height; ++i) {
    for (int j = 0; j < width; ++j) {
      double t = 1, col[3] = {0, 0, 0};
      for (const RefSplat& r : refs) {
        const double dx = j - r.u, dy = i - r.v;
        const double q = r.ia * dx * dx + 2 * r.ib * dx * dy + r.ic * dy * dy;
        const double alpha = std::min(0.99, r.opacity * std::exp(-0.5 * q));
        if (alpha < 1.0 / 255.0) continue;
        const double test_t = t * (1 - alpha);
        if (test_t < 1e-4) break;
        for (int c = 0; c < 3; ++c) col[c] += r.rgb[c] * alpha * t;
        t = test_t;
      }
      double* o = &img[(static_cast<size_t>(i) * width + j) * 4];
      for (int c = 0; c < 3; ++c) o[c] = col[c] + t * bg[c];
      o[3] = 1 - t;
    }
  }
  return img;
}

double Psnr(const RgbaImageF& a, const std::vector<double>& b) {
  double se = 0;
  for (size_t i = 0; i < b.size(); ++i) {
    const double d = std::clamp<double>(a.data[i], 0, 1) - std::clamp(b[i], 0.0, 1.0);
    se += d * d;
  }
  const double mse = se / b.size();
  return mse <= 0 ? 200.0 : 10 * std::log10(1.0 / mse);
}

GaussianSplats RandomScene(int n, int degree, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> pos(0.0f, 20.0f), hz(0.0f, 4.0f),
      ls(std::log(0.04f), std::log(1.2f)), uni(-1.0f, 1.0f);
  std::normal_distribution<float> g(0.0f, 1.0f);
  GaussianSplats s;
  s.sh_degree = degree;
  const int k = s.NumShCoefficients();
  for (int i = 0; i < n; ++i) {
    s.positions.insert(s.positions.end(), {pos(rng), pos(rng), hz(rng)});
    for (int j = 0; j < k; ++j) {
      for (int c = 0; c < 3; ++c) s.sh.push_back(j == 0 ? 1.2f * g(rng) : 0.35f * g(rng));
    }
    s.opacity_logit.push_back(2.0f * g(rng));
    s.log_scales.insert(s.log_scales.end(), {ls(rng), ls(rng), ls(rng)});
    s.rotations.insert(s.rotations.end(), {g(rng), g(rng), g(rng), g(rng)});
  }
  return s;
}

struct ViewCase {
  const char* name;
  NadirView view;
};

TEST(SplatRasterizer, MatchesTheFloat64PerPixelReference) {
  NadirView whole;
  whole.center = Eigen::Vector2d(10, 10);
  whole.gsd = 21.0 / 128;
  whole.width = whole.height = 128;
  NadirView crop;  // off-centre, non-square, partly outside the scene
  crop.center = Eigen::Vector2d(15.3, 3.1);
  crop.gsd = 0.071;
  crop.width = 109;
  crop.height = 61;
  const double bg[3] = {0.1, 0.2, 0.3};
  SplatRenderOptions options;
  options.background = Eigen::Vector3f(0.1f, 0.2f, 0.3f);
  for (int degree : {0, 3}) {
    const GaussianSplats s = RandomScene(1500, degree, 11 + degree);
    for (const ViewCase& vc : {ViewCase{"whole", whole}, ViewCase{"crop", crop}}) {
      const std::vector<double> ref =
          RefRender(s, RefNadir(vc.view), vc.view.width, vc.view.height, bg);
      // Both builds of the compositor: the one this CPU gets and the
      // x86-64 baseline one (the same on a CPU without AVX2).
      RgbaImageF images[2];
      for (int baseline = 0; baseline < 2; ++baseline) {
        SplatRenderOptions o = options;
        o.cpu_dispatch = baseline == 0;
        RgbaImageF& img = images[baseline];
        const SplatRenderReport rep = RenderSplats(s, vc.view, o, &img);
        ASSERT_EQ(img.width, vc.view.width);
        ASSERT_EQ(img.height, vc.view.height);
        const double psnr = Psnr(img, ref);
        RecordProperty(
            std::string("psnr_deg") + std::to_string(degree) + "_" + vc.name + "_" + rep.kernel,
            std::to_string(psnr));
        std::printf("[ psnr ] degree %d %-5s %-8s %.1f dB (%lld visible, %lld tile entries)\n",
                    degree, vc.name, rep.kernel.c_str(), psnr,
                    static_cast<long long>(rep.num_visible),
                    static_cast<long long>(rep.num_tile_entries));
        EXPECT_GE(psnr, 35.0) << "degree " << degree << " " << vc.name << " " << rep.kernel;
      }
      // They differ by float rounding (FMA or not); a pixel may flip at the
      // 1/255 cut (at most alpha T <= 1/255 of a difference there).
      double max_diff = 0, se = 0;
      for (size_t i = 0; i < images[0].data.size(); ++i) {
        const double d = images[0].data[i] - images[1].data[i];
        max_diff = std::max(max_diff, std::abs(d));
        se += d * d;
      }
      EXPECT_LT(max_diff, 0.01) << "the two compositor builds disagree";
      const double mse = se / images[0].data.size();
      EXPECT_GT(mse <= 0 ? 200.0 : 10 * std::log10(1.0 / mse), 100.0)
          << "the two compositor builds disagree";
    }
  }
}

TEST(SplatRasterizer, PinholeMatchesTheReference) {
  const GaussianSplats s = RandomScene(800, 3, 5);
  PinholeView view;
  view.camera.model = CameraModelId::kPinhole;
  view.camera.width = 96;
  view.camera.height = 80;
  const double f = 110;
  view.camera.params = {f, f, 48, 40};
  // Straight down from (10, 10, 30): camera x = +X, y = -Y, z = -Z.
  const Eigen::Matrix3d r = Eigen::Vector3d(1, -1, -1).asDiagonal();
  const Eigen::Vector3d c(10, 10, 30);
  view.cam_from_world = Rigid3(Eigen::Quaterniond(r), -(r * c));
  RgbaImageF img;
  RenderSplats(s, view, SplatRenderOptions{}, &img);
  const double bg[3] = {0, 0, 0};
  const double psnr = Psnr(img, RefRender(s, RefPinholeDown(f, 96, 80, 10, 10, 30), 96, 80, bg));
  std::printf("[ psnr ] pinhole degree 3 %.1f dB\n", psnr);
  EXPECT_GE(psnr, 35.0);
}

TEST(SplatRasterizer, SingleGaussianFootprintIsItsAnalyticEllipse) {
  // Elongated along model direction 30 degrees (counter-clockwise from +X).
  GaussianSplats s;
  s.origin = Eigen::Vector3d(500000, 4000000, 200);  // large coordinates through the origin
  const double yaw = 30.0 * M_PI / 180.0, sx = 1.5, sy = 0.4, sz = 0.2;
  s.positions = {5.3f, 4.2f, 1.0f};
  s.sh = {0.0f, 0.0f, 0.0f};
  s.opacity_logit = {1.0f};
  s.log_scales = {static_cast<float>(std::log(sx)), static_cast<float>(std::log(sy)),
                  static_cast<float>(std::log(sz))};
  s.rotations = {static_cast<float>(std::cos(yaw / 2)), 0.0f, 0.0f,
                 static_cast<float>(std::sin(yaw / 2))};
  NadirView view;
  view.center = Eigen::Vector2d(500005, 4000005);
  view.gsd = 0.1;
  view.width = 100;
  view.height = 90;
  RgbaImageF img;
  RenderSplats(s, view, SplatRenderOptions{}, &img);

  // Analytic: mean pixel, pixel-frame covariance (y flipped) + 0.3.
  const double u = (500005.3 - (500005 - 5.0)) / 0.1 - 0.5;    // 52.5
  const double v = ((4000005 + 4.5) - 4000004.2) / 0.1 - 0.5;  // 52.5
  const double c = std::cos(yaw), sn = std::sin(yaw);
  // Model-frame axis (c, s) appears in pixels as (c, -s).
  const double g2 = 0.01;
  const double a = (c * c * sx * sx + sn * sn * sy * sy) / g2 + 0.3;
  const double b = -(c * sn * (sx * sx - sy * sy)) / g2;
  const double d = (sn * sn * sx * sx + c * c * sy * sy) / g2 + 0.3;
  const double det = a * d - b * b;
  const double op = 1.0 / (1.0 + std::exp(-1.0));
  const double r2 = 2.0 * std::log(255.0 * op);
  int inside = 0, mismatched = 0;
  double max_err = 0;
  for (int i = 0; i < view.height; ++i) {
    for (int j = 0; j < view.width; ++j) {
      const double dx = j - u, dy = i - v;
      const double q = (d * dx * dx - 2 * b * dx * dy + a * dy * dy) / det;
      const double expect = q <= r2 ? std::min(0.99, op * std::exp(-0.5 * q)) : 0.0;
      const float got = img.Pixel(j, i)[3];
      if (std::abs(q - r2) > 1e-3 && ((q < r2) != (got > 0))) ++mismatched;
      inside += q < r2;
      max_err = std::max(max_err, std::abs(expect - got));
      // Colour sh = 0: 0.5 * alpha.
      EXPECT_NEAR(img.Pixel(j, i)[0], 0.5 * got, 1e-6);
    }
  }
  EXPECT_EQ(mismatched, 0);
  EXPECT_GT(inside, 500);
  EXPECT_LT(max_err, 1e-5);
  // The long axis points to the upper right on screen (model +30 degrees).
  const double l = 20.0;
  const float* up_right =
      img.Pixel(static_cast<int>(u + l * c + 0.5), static_cast<int>(v - l * sn + 0.5));
  const float* down_right =
      img.Pixel(static_cast<int>(u + l * c + 0.5), static_cast<int>(v + l * sn + 0.5));
  EXPECT_GT(up_right[3], 0.2f);
  EXPECT_LT(down_right[3], 0.01f);
}

TEST(SplatRasterizer, FrontToBackNearestWinsAndEmptyIsBackground) {
  GaussianSplats s;
  s.positions = {0, 0, 1, 0, 0, 2};  // the second is higher: nearer for a nadir view
  const float red = (1.0f - 0.5f) / 0.28209479f, dark = (0.0f - 0.5f) / 0.28209479f;
  s.sh = {red, dark, dark, dark, dark, red};
  s.opacity_logit = {10, 10};
  s.log_scales = {0, 0, 0, 0, 0, 0};
  s.rotations = {1, 0, 0, 0, 1, 0, 0, 0};
  NadirView view;
  view.gsd = 0.1;
  view.width = view.height = 20;
  SplatRenderOptions options;
  options.background = Eigen::Vector3f(0, 1, 0);
  RgbaImageF img;
  RenderSplats(s, view, options, &img);
  const float* p = img.Pixel(10, 10);
  EXPECT_NEAR(p[2], 0.99f, 1e-3f);  // blue (the upper one) in front
  EXPECT_LT(p[0], 0.02f);
  EXPECT_GT(p[3], 0.985f);  // alpha capped at 0.99 per splat
  // Nothing in view: background with alpha 0.
  view.center = Eigen::Vector2d(100, 100);
  RenderSplats(s, view, options, &img);
  EXPECT_EQ(img.Pixel(3, 4)[1], 1.0f);
  EXPECT_EQ(img.Pixel(3, 4)[3], 0.0f);
}

TEST(SplatRasterizer, DeterministicAcrossThreadCounts) {
  const GaussianSplats s = RandomScene(3000, 1, 3);
  NadirView view;
  view.center = Eigen::Vector2d(10, 10);
  view.gsd = 0.1;
  view.width = 200;
  view.height = 150;
  SplatRenderOptions one, two;
  one.num_threads = 1;
  two.num_threads = 3;
  RgbaImageF a, b;
  RenderSplats(s, view, one, &a);
  RenderSplats(s, view, two, &b);
  EXPECT_EQ(a.data, b.data);
}

TEST(NadirView, SamplingJsonAndCoverage) {
  NadirView v;
  v.center = Eigen::Vector2d(100, 200);
  v.gsd = 0.5;
  v.width = 40;
  v.height = 20;
  const Eigen::Matrix<double, 2, 3> m = v.ModelFromPixelMatrix();
  // Pixel (0, 0): x = X - W*G/2 + G/2, y = Y + H*G/2 - G/2.
  EXPECT_DOUBLE_EQ(m(0, 2), 100 - 10 + 0.25);
  EXPECT_DOUBLE_EQ(m(1, 2), 200 + 5 - 0.25);
  EXPECT_DOUBLE_EQ(m(1, 1), -0.5);
  const Eigen::Vector2d px(7.25, 3.5);
  EXPECT_TRUE(v.PixelFromModel(v.ModelFromPixel(px)).isApprox(px));
  const NadirView r = NadirViewFromJson(JsonFromNadirView(v, "leveled", "splats"), "test");
  EXPECT_EQ(r.center, v.center);
  EXPECT_EQ(r.width, 40);
  EXPECT_EQ(JsonFromNadirView(v)["model_from_pixel"][0][0].get<double>(), 0.5);

  PartialNadirView p;
  p.gsd = 0.25;
  const NadirView c = CompleteNadirView(p, Eigen::Vector2d(0, 0), Eigen::Vector2d(10, 5));
  EXPECT_EQ(c.width, 40);
  EXPECT_EQ(c.height, 20);
  EXPECT_EQ(c.center, Eigen::Vector2d(5, 2.5));
  PartialNadirView q;
  q.width = 100;
  const NadirView d = CompleteNadirView(q, Eigen::Vector2d(0, 0), Eigen::Vector2d(10, 5));
  EXPECT_DOUBLE_EQ(d.gsd, 0.1);
  EXPECT_EQ(d.height, 50);
  // A gsd that would make the longer side leave [min, max] is coarsened or refined.
  PartialNadirView bounded;
  bounded.gsd = 0.001;
  bounded.min_long_side = 64;
  bounded.max_long_side = 512;
  const NadirView fine = CompleteNadirView(bounded, Eigen::Vector2d(0, 0), Eigen::Vector2d(10, 5));
  EXPECT_EQ(fine.width, 512);
  EXPECT_DOUBLE_EQ(fine.gsd, 10.0 / 512);
  bounded.gsd = 1.0;
  const NadirView coarse =
      CompleteNadirView(bounded, Eigen::Vector2d(0, 0), Eigen::Vector2d(10, 5));
  EXPECT_EQ(coarse.width, 64);
  EXPECT_EQ(coarse.height, 32);
  bounded.gsd = 0.05;  // inside the bounds: kept
  EXPECT_DOUBLE_EQ(CompleteNadirView(bounded, Eigen::Vector2d(0, 0), Eigen::Vector2d(10, 5)).gsd,
                   0.05);
}

TEST(PointsToSplats, SparsePointsRenderClosed) {
  // Jittered ground points every ~1 m: the render at 0.1 m must be closed.
  PointCloud cloud;
  std::mt19937 rng(4);
  std::uniform_real_distribution<double> jitter(-0.35, 0.35), z(-0.02, 0.02);
  for (int y = 0; y < 30; ++y) {
    for (int x = 0; x < 30; ++x) {
      cloud.positions.emplace_back(x + jitter(rng), y + jitter(rng), z(rng));
      cloud.colors.emplace_back(200, 100, 50);
    }
  }
  PointSplatReport rep;
  const GaussianSplats s = SplatsFromPoints(cloud, PointSplatOptions{}, &rep);
  ASSERT_EQ(s.size(), cloud.size());
  EXPECT_GT(rep.num_flattened, cloud.size() * 9 / 10);
  EXPECT_GT(rep.median_sigma, 0.4);
  EXPECT_LT(rep.median_sigma, 1.2);
  NadirView view;
  view.center = Eigen::Vector2d(14.5, 14.5);
  view.gsd = 0.1;
  view.width = view.height = 200;  // the inner 20 m x 20 m
  RgbaImageF img;
  RenderSplats(s, view, SplatRenderOptions{}, &img);
  int open = 0;
  double red = 0;
  for (int i = 0; i < view.height; ++i) {
    for (int j = 0; j < view.width; ++j) {
      open += img.Pixel(j, i)[3] < 0.9f;
      red += img.Pixel(j, i)[0];
    }
  }
  EXPECT_EQ(open, 0);
  EXPECT_NEAR(red / (200.0 * 200.0), 200.0 / 255.0, 0.02);
}

// The footprint cap (issue 17): bounds the work of degenerate splats and
// leaves every ordinary render as it was.
SplatRenderOptions Uncapped() {
  SplatRenderOptions o;
  o.huge_view_fraction = 1.0;
  o.max_huge_work_px = std::numeric_limits<int64_t>::max();
  return o;
}

NadirView SquareView(double center, double gsd, int side) {
  NadirView view;
  view.center = Eigen::Vector2d(center, center);
  view.gsd = gsd;
  view.width = view.height = side;
  return view;
}

TEST(SplatFootprintCap, OrdinaryScenesRenderExactlyAsWithoutIt) {
  // Splats up to 1.2 units (3 sigma ~ 36 px at 0.1): none near 1/16 of the view.
  const GaussianSplats s = RandomScene(4000, 1, 11);
  const NadirView view = SquareView(10, 0.1, 200);
  RgbaImageF capped, uncapped;
  const SplatRenderReport rep = RenderSplats(s, view, SplatRenderOptions{}, &capped);
  RenderSplats(s, view, Uncapped(), &uncapped);
  EXPECT_EQ(rep.num_clipped, 0);
  EXPECT_EQ(capped.data, uncapped.data);
  // A few huge splats (under the budget) are composited as before too.
  GaussianSplats big = s;
  for (int i = 0; i < 20; ++i) {
    for (int c = 0; c < 3; ++c) big.log_scales[3 * i + c] = std::log(8.0f);
  }
  const SplatRenderReport big_rep = RenderSplats(big, view, SplatRenderOptions{}, &capped);
  RenderSplats(big, view, Uncapped(), &uncapped);
  EXPECT_GE(big_rep.num_huge, 10);
  EXPECT_EQ(big_rep.num_clipped, 0);
  EXPECT_EQ(capped.data, uncapped.data);
}

TEST(SplatFootprintCap, HugeSplatsPastTheBudgetAreClippedBehindTheFrontOnes) {
  // 3000 faint splats each covering the whole view: without the cap every
  // pixel evaluates all of them.
  GaussianSplats s;
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  for (int i = 0; i < 3000; ++i) {
    s.positions.insert(s.positions.end(), {5 + u(rng), 5 + u(rng), 100 * u(rng)});
    s.sh.insert(s.sh.end(), {u(rng), u(rng), u(rng)});
    s.opacity_logit.push_back(-4.0f);
    s.log_scales.insert(s.log_scales.end(), {std::log(50.0f), std::log(50.0f), 0.0f});
    s.rotations.insert(s.rotations.end(), {1, 0, 0, 0});
  }
  const NadirView view = SquareView(5.5, 0.1, 128);
  const int64_t view_px = 128 * 128;
  SplatRenderOptions o;
  o.max_huge_work_px = 200 * view_px;
  RgbaImageF capped;
  const SplatRenderReport rep = RenderSplats(s, view, o, &capped);
  EXPECT_EQ(rep.num_huge, 3000);
  EXPECT_EQ(rep.num_clipped, 2800);
  EXPECT_LE(rep.num_evaluations, 200 * view_px);
  // What is kept is the 200 front-most (highest) splats, composited as ever.
  std::vector<int> order(3000);
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(),
            [&](int a, int b) { return s.positions[3 * a + 2] > s.positions[3 * b + 2]; });
  GaussianSplats front;
  for (int k = 0; k < 200; ++k) {
    const int i = order[k];
    front.positions.insert(front.positions.end(), &s.positions[3 * i], &s.positions[3 * i + 3]);
    front.sh.insert(front.sh.end(), &s.sh[3 * i], &s.sh[3 * i + 3]);
    front.opacity_logit.push_back(s.opacity_logit[i]);
    front.log_scales.insert(front.log_scales.end(), &s.log_scales[3 * i], &s.log_scales[3 * i + 3]);
    front.rotations.insert(front.rotations.end(), &s.rotations[4 * i], &s.rotations[4 * i + 4]);
  }
  RgbaImageF expected;
  RenderSplats(front, view, Uncapped(), &expected);
  EXPECT_EQ(capped.data, expected.data);
}

TEST(PointsToSplats, PointsAtOnePositionTakeTheirPositionsShape) {
  // 30 000 points at one place among a grid (a degenerate cloud: the k-d
  // tree's leaf of identical points used to be scanned by every query).
  PointCloud cloud, distinct;
  for (int y = 0; y < 20; ++y) {
    for (int x = 0; x < 20; ++x) distinct.positions.emplace_back(x * 0.5, y * 0.5, 0.1 * (x % 3));
  }
  cloud = distinct;
  std::vector<size_t> of(cloud.size());
  std::iota(of.begin(), of.end(), 0);
  for (int i = 0; i < 30000; ++i) {
    cloud.positions.push_back(distinct.positions[42]);
    of.push_back(42);
  }
  PointSplatOptions o;
  o.flatten = false;
  const GaussianSplats s = SplatsFromPoints(cloud, o, nullptr);
  const GaussianSplats d = SplatsFromPoints(distinct, o, nullptr);
  ASSERT_EQ(s.size(), cloud.size());
  for (size_t i = 0; i < cloud.size(); i += 97) {
    for (int c = 0; c < 3; ++c) {
      ASSERT_FLOAT_EQ(s.log_scales[3 * i + c], d.log_scales[3 * of[i] + c]) << i;
    }
  }
}

}  // namespace
}  // namespace geoalign
