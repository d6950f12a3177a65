#include "render/splat_rasterizer.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <stdexcept>

#include "core/parallel.h"

namespace geoalign {
namespace {

constexpr int kTile = 16;
constexpr float kMinAlpha = 1.0f / 255.0f;
constexpr float kMaxAlpha = 0.99f;
constexpr float kMinTransmittance = 1e-4f;

// The reference implementation's real spherical-harmonics constants.
constexpr float kShC0 = 0.28209479177387814f;
constexpr float kShC1 = 0.4886025119029199f;
constexpr float kShC2[5] = {1.0925484305920792f, -1.0925484305920792f, 0.31539156525252005f,
                            -1.0925484305920792f, 0.5462742152960396f};
constexpr float kShC3[7] = {-0.5900435899266435f, 2.890611442640554f,   -0.4570457994644658f,
                            0.3731763325901154f,  -0.4570457994644658f, 1.445305721320277f,
                            -0.5900435899266435f};

// One projected Gaussian: what the compositor needs (52 bytes).
struct Projected {
  float u, v;               // mean, pixel coordinates (pixel centres at integers)
  float ca, cb, cc;         // conic: inverse of the 2D covariance [[a, b], [b, c]]
  float opacity;            // sigmoid(opacity logit)
  float rgb[3];             // colour, clamped at 0
  float depth;              // front to back = ascending
  uint16_t x0, y0, x1, y1;  // inclusive pixel box where alpha can reach 1/255; x0 > x1: culled
};
static_assert(sizeof(Projected) == 48, "Projected layout");

// Orders floats as unsigned integers (ascending).
inline uint32_t SortableBits(float f) {
  uint32_t b;
  std::memcpy(&b, &f, 4);
  return (b & 0x80000000u) ? ~b : (b | 0x80000000u);
}

double Seconds(std::chrono::steady_clock::time_point a, std::chrono::steady_clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

void CheckSplats(const GaussianSplats& s) {
  const size_t n = s.size();
  if (s.sh_degree < 0 || s.sh_degree > 3) {
    throw std::invalid_argument("RenderSplats: SH degree must be 0..3");
  }
  const size_t k = static_cast<size_t>(s.NumShCoefficients());
  if (s.positions.size() != 3 * n || s.sh.size() != 3 * k * n || s.log_scales.size() != 3 * n ||
      s.rotations.size() != 4 * n) {
    throw std::invalid_argument("RenderSplats: inconsistent GaussianSplats array sizes");
  }
  if (n >= (1ull << 32)) throw std::invalid_argument("RenderSplats: too many splats");
}

// The nadir view: u = (x - x_left) / G - 0.5, v = (y_top - y) / G - 0.5.
struct NadirProjection {
  double x_left = 0, y_top = 0, inv_gsd = 1;  // relative to the splats' origin

  bool Map(const Eigen::Vector3d& p, double* u, double* v, float* depth,
           Eigen::Matrix<double, 2, 3>* t, Eigen::Vector3f* dir) const {
    *u = (p.x() - x_left) * inv_gsd - 0.5;
    *v = (y_top - p.y()) * inv_gsd - 0.5;
    *depth = -static_cast<float>(p.z());
    *t << inv_gsd, 0, 0, 0, -inv_gsd, 0;
    *dir = Eigen::Vector3f(0, 0, -1);
    return true;
  }
};

// A pinhole camera (the reference's EWA Jacobian with its 1.3 x FoV clamp).
struct PinholeProjection {
  Eigen::Matrix3d r;       // cam_from_world rotation
  Eigen::Vector3d t;       // translation for positions relative to the origin
  Eigen::Vector3d center;  // camera centre relative to the origin
  double fx, fy, cx, cy, near, lim_x, lim_y;

  bool Map(const Eigen::Vector3d& p, double* u, double* v, float* depth,
           Eigen::Matrix<double, 2, 3>* jw, Eigen::Vector3f* dir) const {
    const Eigen::Vector3d c = r * p + t;
    if (!(c.z() > near)) return false;
    const double iz = 1.0 / c.z();
    *u = fx * c.x() * iz + cx - 0.5;  // COLMAP convention to pixel centres at integers
    *v = fy * c.y() * iz + cy - 0.5;
    *depth = static_cast<float>(c.z());
    const double tx = std::clamp(c.x() * iz, -lim_x, lim_x) * c.z();
    const double ty = std::clamp(c.y() * iz, -lim_y, lim_y) * c.z();
    Eigen::Matrix<double, 2, 3> j;
    j << fx * iz, 0, -fx * tx * iz * iz, 0, fy * iz, -fy * ty * iz * iz;
    *jw = j * r;
    *dir = (p - center).normalized().cast<float>();
    return true;
  }
};

template <typename Projection>
void ProjectSplats(const GaussianSplats& s, const Projection& proj, int width, int height,
                   const SplatRenderOptions& options, std::vector<Projected>* out) {
  const int64_t n = static_cast<int64_t>(s.size());
  const int k = s.NumShCoefficients();
  out->resize(static_cast<size_t>(n));
  const double low_pass = options.low_pass_px2;
  ParallelFor(
      0, n,
      [&](int64_t i, int) {
        Projected& o = (*out)[i];
        o.x0 = 1;
        o.x1 = 0;  // culled unless set below
        const float* pf = &s.positions[3 * i];
        const Eigen::Vector3d p(pf[0], pf[1], pf[2]);
        double u, v;
        Eigen::Matrix<double, 2, 3> jw;
        Eigen::Vector3f dir;
        if (!proj.Map(p, &u, &v, &o.depth, &jw, &dir)) return;
        const double opacity = 1.0 / (1.0 + std::exp(-static_cast<double>(s.opacity_logit[i])));
        if (!(opacity >= kMinAlpha)) return;

        const float* q = &s.rotations[4 * i];
        const Eigen::Matrix3d rot =
            Eigen::Quaterniond(q[0], q[1], q[2], q[3]).normalized().toRotationMatrix();
        const float* ls = &s.log_scales[3 * i];
        const Eigen::Vector3d s2(std::exp(2.0 * ls[0]), std::exp(2.0 * ls[1]),
                                 std::exp(2.0 * ls[2]));
        const Eigen::Matrix<double, 2, 3> m = jw * rot;  // J W R
        const Eigen::Matrix2d cov = m * s2.asDiagonal() * m.transpose();
        const double a = cov(0, 0) + low_pass, b = cov(0, 1), c = cov(1, 1) + low_pass;
        const double det = a * c - b * b;
        if (!(det > 0) || !std::isfinite(det)) return;

        // Where opacity * exp(-q / 2) >= 1/255: q <= r2.
        const double r2 = 2.0 * std::log(255.0 * opacity) * (1.0 + 1e-4) + 1e-4;
        const double hx = std::sqrt(r2 * a), hy = std::sqrt(r2 * c);
        const double bx0 = std::max(0.0, std::ceil(u - hx));
        const double bx1 = std::min(width - 1.0, std::floor(u + hx));
        const double by0 = std::max(0.0, std::ceil(v - hy));
        const double by1 = std::min(height - 1.0, std::floor(v + hy));
        if (!(bx0 <= bx1 && by0 <= by1)) return;  // also catches NaN

        const Eigen::Vector3f col = EvalShColor(s.sh_degree, &s.sh[i * k * 3], dir);
        o.u = static_cast<float>(u);
        o.v = static_cast<float>(v);
        o.ca = static_cast<float>(c / det);
        o.cb = static_cast<float>(-b / det);
        o.cc = static_cast<float>(a / det);
        o.opacity = static_cast<float>(opacity);
        for (int ch = 0; ch < 3; ++ch) o.rgb[ch] = std::max(0.0f, col[ch]);
        o.x0 = static_cast<uint16_t>(bx0);
        o.x1 = static_cast<uint16_t>(bx1);
        o.y0 = static_cast<uint16_t>(by0);
        o.y1 = static_cast<uint16_t>(by1);
      },
      options.num_threads, 1024);
}

// Composites one tile (pure function of its sorted keys).
struct TileCounters {
  int64_t evaluations = 0;
  int64_t blended = 0;
  char pad[48];  // one cache line per thread
};

void CompositeTile(const std::vector<Projected>& proj, const uint64_t* keys, size_t num_keys,
                   int tx0, int ty0, int tw, int th, const Eigen::Vector3f& background,
                   RgbaImageF* image, TileCounters* counters) {
  int64_t evaluations = 0, blended = 0;
  float trans[kTile * kTile];
  float color[kTile * kTile][3];
  bool done[kTile * kTile];
  for (int p = 0; p < kTile * kTile; ++p) {
    trans[p] = 1.0f;
    color[p][0] = color[p][1] = color[p][2] = 0.0f;
    done[p] = false;
  }
  int remaining = tw * th;
  const int tx1 = tx0 + tw - 1, ty1 = ty0 + th - 1;
  for (size_t e = 0; e < num_keys && remaining > 0; ++e) {
    const Projected& s = proj[static_cast<uint32_t>(keys[e])];
    const int bx0 = std::max<int>(s.x0, tx0), bx1 = std::min<int>(s.x1, tx1);
    const int y0 = std::max<int>(s.y0, ty0), y1 = std::min<int>(s.y1, ty1);
    // alpha >= 1/255  <=>  power >= power_cut  <=>  q = -2 power <= r2.
    const float power_cut = -std::log(255.0f * s.opacity);
    const float r2 = -2.0f * power_cut * (1.0f + 1e-3f) + 1e-3f;
    const float inv_ca = 1.0f / s.ca;
    for (int y = y0; y <= y1; ++y) {
      const float dy = static_cast<float>(y) - s.v;
      // The row's span of the ellipse q <= r2: ca dx^2 + 2 cb dy dx + cc dy^2 <= r2.
      const float disc = s.cb * s.cb * dy * dy - s.ca * (s.cc * dy * dy - r2);
      if (disc < 0.0f) continue;
      const float half = std::sqrt(disc) * inv_ca, mid = s.u - s.cb * dy * inv_ca;
      const int x0 = std::max(bx0, static_cast<int>(std::ceil(mid - half)));
      const int x1 = std::min(bx1, static_cast<int>(std::floor(mid + half)));
      const int row = (y - ty0) * kTile - tx0;
      for (int x = x0; x <= x1; ++x) {
        const int p = row + x;
        if (done[p]) continue;
        const float dx = static_cast<float>(x) - s.u;
        const float power = -0.5f * (s.ca * dx * dx + s.cc * dy * dy) - s.cb * dx * dy;
        if (power < power_cut) continue;  // alpha < 1/255 without the exp
        ++evaluations;
        const float alpha = std::min(kMaxAlpha, s.opacity * std::exp(power));
        if (alpha < kMinAlpha) continue;
        const float test_t = trans[p] * (1.0f - alpha);
        if (test_t < kMinTransmittance) {
          done[p] = true;
          --remaining;
          continue;
        }
        ++blended;
        const float w = alpha * trans[p];
        color[p][0] += s.rgb[0] * w;
        color[p][1] += s.rgb[1] * w;
        color[p][2] += s.rgb[2] * w;
        trans[p] = test_t;
      }
    }
  }
  for (int y = 0; y < th; ++y) {
    for (int x = 0; x < tw; ++x) {
      const int p = y * kTile + x;
      float* out = image->Pixel(tx0 + x, ty0 + y);
      for (int ch = 0; ch < 3; ++ch) out[ch] = color[p][ch] + trans[p] * background[ch];
      out[3] = 1.0f - trans[p];
    }
  }
  counters->evaluations += evaluations;
  counters->blended += blended;
}

template <typename Projection>
SplatRenderReport Render(const GaussianSplats& splats, const Projection& projection, int width,
                         int height, const SplatRenderOptions& options, RgbaImageF* image) {
  using Clock = std::chrono::steady_clock;
  SplatRenderReport report;
  report.num_splats = static_cast<int64_t>(splats.size());
  const auto t0 = Clock::now();
  std::vector<Projected> proj;
  ProjectSplats(splats, projection, width, height, options, &proj);
  const auto t1 = Clock::now();

  // Binning: per chunk of splats, per tile counts; then cursors; then keys.
  // Deterministic: within a tile the keys come in splat order, then sorted.
  const int ntx = (width + kTile - 1) / kTile, nty = (height + kTile - 1) / kTile;
  const size_t ntiles = static_cast<size_t>(ntx) * nty;
  const int64_t n = static_cast<int64_t>(proj.size());
  const int64_t nchunks = std::clamp<int64_t>(n / 16384, 1, 64);
  const int64_t chunk = (n + nchunks - 1) / std::max<int64_t>(1, nchunks);
  std::vector<uint32_t> cursor(static_cast<size_t>(nchunks) * ntiles, 0);
  std::vector<int64_t> visible(nchunks, 0);
  ParallelFor(
      0, nchunks,
      [&](int64_t c, int) {
        uint32_t* counts = &cursor[static_cast<size_t>(c) * ntiles];
        const int64_t end = std::min(n, (c + 1) * chunk);
        for (int64_t i = c * chunk; i < end; ++i) {
          const Projected& s = proj[i];
          if (s.x0 > s.x1) continue;
          ++visible[c];
          for (int ty = s.y0 / kTile; ty <= s.y1 / kTile; ++ty) {
            for (int tx = s.x0 / kTile; tx <= s.x1 / kTile; ++tx) ++counts[ty * ntx + tx];
          }
        }
      },
      options.num_threads);
  // Cursors: tile t's keys start at tile_start[t]; chunk c's at the sum of
  // the counts of the chunks before it (all loops run over memory in order).
  std::vector<uint64_t> tile_start(ntiles + 1, 0);
  for (int64_t c = 0; c < nchunks; ++c) {
    const uint32_t* counts = &cursor[static_cast<size_t>(c) * ntiles];
    for (size_t t = 0; t < ntiles; ++t) tile_start[t + 1] += counts[t];
  }
  for (size_t t = 0; t < ntiles; ++t) tile_start[t + 1] += tile_start[t];
  const uint64_t total = tile_start[ntiles];
  if (total > 0xFFFFFFFFull) throw std::invalid_argument("RenderSplats: too many tile entries");
  {
    std::vector<uint32_t> running(tile_start.begin(), tile_start.end() - 1);
    for (int64_t c = 0; c < nchunks; ++c) {
      uint32_t* cur = &cursor[static_cast<size_t>(c) * ntiles];
      for (size_t t = 0; t < ntiles; ++t) {
        const uint32_t count = cur[t];
        cur[t] = running[t];
        running[t] += count;
      }
    }
  }
  std::vector<uint64_t> keys(total);
  ParallelFor(
      0, nchunks,
      [&](int64_t c, int) {
        uint32_t* cur = &cursor[static_cast<size_t>(c) * ntiles];
        const int64_t end = std::min(n, (c + 1) * chunk);
        for (int64_t i = c * chunk; i < end; ++i) {
          const Projected& s = proj[i];
          if (s.x0 > s.x1) continue;
          const uint64_t key =
              (static_cast<uint64_t>(SortableBits(s.depth)) << 32) | static_cast<uint64_t>(i);
          for (int ty = s.y0 / kTile; ty <= s.y1 / kTile; ++ty) {
            for (int tx = s.x0 / kTile; tx <= s.x1 / kTile; ++tx) keys[cur[ty * ntx + tx]++] = key;
          }
        }
      },
      options.num_threads);
  const auto t2 = Clock::now();

  image->width = width;
  image->height = height;
  image->data.assign(static_cast<size_t>(width) * height * 4, 0.0f);
  std::vector<TileCounters> counters(EffectiveNumThreads(options.num_threads));
  ParallelFor(
      0, static_cast<int64_t>(ntiles),
      [&](int64_t t, int thread) {
        uint64_t* begin = keys.data() + tile_start[t];
        uint64_t* end = keys.data() + tile_start[t + 1];
        std::sort(begin, end);
        const int tx = static_cast<int>(t % ntx), ty = static_cast<int>(t / ntx);
        const int x0 = tx * kTile, y0 = ty * kTile;
        CompositeTile(proj, begin, static_cast<size_t>(end - begin), x0, y0,
                      std::min(kTile, width - x0), std::min(kTile, height - y0), options.background,
                      image, &counters[thread]);
      },
      options.num_threads, 4);
  const auto t3 = Clock::now();

  for (int64_t v : visible) report.num_visible += v;
  for (const TileCounters& c : counters) {
    report.num_evaluations += c.evaluations;
    report.num_blended += c.blended;
  }
  report.num_tile_entries = static_cast<int64_t>(total);
  report.preprocess_s = Seconds(t0, t1);
  report.binning_s = Seconds(t1, t2);
  report.composite_s = Seconds(t2, t3);
  report.work_bytes =
      static_cast<int64_t>(proj.size() * sizeof(Projected) + keys.size() * sizeof(uint64_t) +
                           cursor.size() * sizeof(uint32_t) + tile_start.size() * sizeof(uint64_t));
  return report;
}

void CheckOptions(const SplatRenderOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument("RenderSplats: " + error);
}

}  // namespace

bool SplatRenderOptions::IsValid(std::string* error) const {
  if (!background.allFinite()) return *error = "background must be finite", false;
  if (!(low_pass_px2 >= 0) || !std::isfinite(low_pass_px2)) {
    return *error = "low_pass_px2 must be >= 0", false;
  }
  return true;
}

Eigen::Vector3f EvalShColor(int degree, const float* sh, const Eigen::Vector3f& dir) {
  auto coef = [sh](int k) { return Eigen::Vector3f(sh[3 * k], sh[3 * k + 1], sh[3 * k + 2]); };
  Eigen::Vector3f result = kShC0 * coef(0);
  if (degree > 0) {
    const float x = dir.x(), y = dir.y(), z = dir.z();
    result = result - kShC1 * y * coef(1) + kShC1 * z * coef(2) - kShC1 * x * coef(3);
    if (degree > 1) {
      const float xx = x * x, yy = y * y, zz = z * z;
      const float xy = x * y, yz = y * z, xz = x * z;
      result = result + kShC2[0] * xy * coef(4) + kShC2[1] * yz * coef(5) +
               kShC2[2] * (2.0f * zz - xx - yy) * coef(6) + kShC2[3] * xz * coef(7) +
               kShC2[4] * (xx - yy) * coef(8);
      if (degree > 2) {
        result = result + kShC3[0] * y * (3.0f * xx - yy) * coef(9) + kShC3[1] * xy * z * coef(10) +
                 kShC3[2] * y * (4.0f * zz - xx - yy) * coef(11) +
                 kShC3[3] * z * (2.0f * zz - 3.0f * xx - 3.0f * yy) * coef(12) +
                 kShC3[4] * x * (4.0f * zz - xx - yy) * coef(13) +
                 kShC3[5] * z * (xx - yy) * coef(14) + kShC3[6] * x * (xx - 3.0f * yy) * coef(15);
      }
    }
  }
  return result + Eigen::Vector3f::Constant(0.5f);
}

ImageU8 ToRgbaU8(const RgbaImageF& image) {
  ImageU8 out(image.width, image.height, 4);
  const size_t n = image.data.size();
  for (size_t i = 0; i < n; ++i) {
    const float v = std::clamp(image.data[i], 0.0f, 1.0f);
    out.data[i] = static_cast<uint8_t>(std::lround(v * 255.0f));
  }
  return out;
}

SplatRenderReport RenderSplats(const GaussianSplats& splats, const NadirView& view,
                               const SplatRenderOptions& options, RgbaImageF* image) {
  std::string error;
  if (!view.IsValid(&error)) throw std::invalid_argument("RenderSplats: " + error);
  CheckOptions(options);
  CheckSplats(splats);
  NadirProjection p;
  p.x_left = view.MinX() - splats.origin.x();
  p.y_top = view.MaxY() - splats.origin.y();
  p.inv_gsd = 1.0 / view.gsd;
  return Render(splats, p, view.width, view.height, options, image);
}

SplatRenderReport RenderSplats(const GaussianSplats& splats, const PinholeView& view,
                               const SplatRenderOptions& options, RgbaImageF* image) {
  std::string error;
  if (!view.IsValid(&error)) throw std::invalid_argument("RenderSplats: " + error);
  CheckOptions(options);
  CheckSplats(splats);
  PinholeProjection p;
  p.r = view.cam_from_world.rotation.toRotationMatrix();
  p.t = p.r * splats.origin + view.cam_from_world.translation;
  p.center = -p.r.transpose() * p.t;
  const Camera& cam = view.camera;
  p.fx = cam.FocalX();
  p.fy = cam.FocalY();
  p.cx = cam.PrincipalX();
  p.cy = cam.PrincipalY();
  p.near = view.near;
  p.lim_x = 1.3 * (0.5 * cam.width / p.fx);
  p.lim_y = 1.3 * (0.5 * cam.height / p.fy);
  return Render(splats, p, cam.width, cam.height, options, image);
}

}  // namespace geoalign
