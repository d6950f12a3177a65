#include "render/splat_rasterizer.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <string>

#include <Eigen/Geometry>

#include "core/cancel.h"
#include "core/huge_pages.h"
#include "core/parallel.h"
#include "core/sh_basis.h"
#include "core/timer.h"

namespace geoalign {
namespace {

constexpr int kTile = 16;
constexpr float kMinAlpha = 1.0f / 255.0f;
constexpr float kMaxAlpha = 0.99f;
constexpr float kMinTransmittance = 1e-4f;

// One projected Gaussian, one cache line: what binning and the compositor
// read. Everything a tile needs per splat is precomputed here, once.
struct alignas(64) Projected {
  float u, v;               // mean, pixel coordinates (pixel centres at integers)
  float ca, cb, cc;         // conic: inverse of the 2D covariance [[a, b], [b, c]]
  float opacity;            // sigmoid(opacity logit)
  float rgb[3];             // colour, clamped at 0
  float power_cut;          // -ln(255 opacity): alpha >= 1/255 <=> power >= power_cut
  float r2;                 // binning: the ellipse q <= r2 (a little over -2 power_cut)
  float depth;              // front to back = ascending
  uint16_t x0, y0, x1, y1;  // inclusive pixel box where alpha can reach 1/255; x0 > x1: culled
};
static_assert(sizeof(Projected) == 64, "Projected layout");

// Orders floats as unsigned integers (ascending).
inline uint32_t SortableBits(float f) {
  uint32_t b;
  std::memcpy(&b, &f, 4);
  return (b & 0x80000000u) ? ~b : (b | 0x80000000u);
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
  ResizeOnHugePages(out, static_cast<size_t>(n));
  const double low_pass = options.low_pass_px2;
  ParallelFor(
      0, (n + 255) / 256,
      [&](int64_t block, int) {
        const int64_t end = std::min(n, (block + 1) * 256);
        for (int64_t i = block * 256; i < end; ++i) {
          Projected& o = (*out)[i];
          o.x0 = 1;
          o.x1 = 0;  // culled unless set below
          const float* pf = &s.positions[3 * i];
          const Eigen::Vector3d p(pf[0], pf[1], pf[2]);
          double u, v;
          Eigen::Matrix<double, 2, 3> jw;
          Eigen::Vector3f dir;
          if (!proj.Map(p, &u, &v, &o.depth, &jw, &dir)) continue;
          const double opacity = 1.0 / (1.0 + std::exp(-static_cast<double>(s.opacity_logit[i])));
          if (!(opacity >= kMinAlpha)) continue;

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
          if (!(det > 0) || !std::isfinite(det)) continue;

          // Where opacity * exp(-q / 2) >= 1/255: q <= r2.
          const double r2 = 2.0 * std::log(255.0 * opacity) * (1.0 + 1e-4) + 1e-4;
          const double hx = std::sqrt(r2 * a), hy = std::sqrt(r2 * c);
          const double bx0 = std::max(0.0, std::ceil(u - hx));
          const double bx1 = std::min(width - 1.0, std::floor(u + hx));
          const double by0 = std::max(0.0, std::ceil(v - hy));
          const double by1 = std::min(height - 1.0, std::floor(v + hy));
          if (!(bx0 <= bx1 && by0 <= by1)) continue;  // also catches NaN

          const Eigen::Vector3f col = EvalShColor(s.sh_degree, &s.sh[i * k * 3], dir);
          o.u = static_cast<float>(u);
          o.v = static_cast<float>(v);
          o.ca = static_cast<float>(c / det);
          o.cb = static_cast<float>(-b / det);
          o.cc = static_cast<float>(a / det);
          o.opacity = static_cast<float>(opacity);
          for (int ch = 0; ch < 3; ++ch) o.rgb[ch] = std::max(0.0f, col[ch]);
          o.power_cut = -std::log(255.0f * o.opacity);
          o.r2 = -2.0f * o.power_cut * (1.0f + 1e-3f) + 1e-3f;
          o.x0 = static_cast<uint16_t>(bx0);
          o.x1 = static_cast<uint16_t>(bx1);
          o.y0 = static_cast<uint16_t>(by0);
          o.y1 = static_cast<uint16_t>(by1);
        }
      },
      options.num_threads, 4);
}

// Calls f(tile index) for every 16x16 tile holding a pixel of the splat's
// box inside its ellipse q <= r2 (the compositor's spans), tile row by tile
// row: the ellipse's x extent over the tile row's band of pixel rows is exact
// (the left edge of an ellipse is convex in y, the right edge concave), so
// only the corners of the box that the ellipse misses are skipped. In double,
// with a 1e-3 px margin: never drops a pixel the compositor would blend.
template <typename F>
inline void ForEachTile(const Projected& s, int ntx, F&& f) {
  const double ca = s.ca, cb = s.cb, cc = s.cc, r2 = s.r2;
  const double det = ca * cc - cb * cb;
  const int ty0 = s.y0 / kTile, ty1 = s.y1 / kTile;
  if (!(det > 0) || s.x1 / kTile == s.x0 / kTile) {
    for (int ty = ty0; ty <= ty1; ++ty) {
      for (int tx = s.x0 / kTile; tx <= s.x1 / kTile; ++tx) f(ty * ntx + tx);
    }
    return;
  }
  const double hx = std::sqrt(r2 * cc / det), hy = std::sqrt(r2 * ca / det);
  // cb dx + cc dy = 0 at the x extremes: dy = cb hx / cc at dx = -hx.
  const double dy_left = cb * hx / cc, dy_right = -dy_left;
  auto half = [&](double dy) {
    return std::sqrt(std::max(0.0, cb * cb * dy * dy - ca * (cc * dy * dy - r2))) / ca;
  };
  for (int ty = ty0; ty <= ty1; ++ty) {
    const int ra = std::max<int>(s.y0, ty * kTile),
              rb = std::min<int>(s.y1, ty * kTile + kTile - 1);
    const double lo = std::max(ra - static_cast<double>(s.v), -hy);
    const double hi = std::min(rb - static_cast<double>(s.v), hy);
    if (lo > hi) continue;
    const double hlo = half(lo), hhi = half(hi);
    const double mlo = -cb * lo / ca, mhi = -cb * hi / ca;
    const double xl = (lo <= dy_left && dy_left <= hi) ? -hx : std::min(mlo - hlo, mhi - hhi);
    const double xr = (lo <= dy_right && dy_right <= hi) ? hx : std::max(mlo + hlo, mhi + hhi);
    const int c0 = std::max<int>(s.x0, static_cast<int>(std::ceil(s.u + xl - 1e-3)));
    const int c1 = std::min<int>(s.x1, static_cast<int>(std::floor(s.u + xr + 1e-3)));
    for (int tx = c0 / kTile; c0 <= c1 && tx <= c1 / kTile; ++tx) f(ty * ntx + tx);
  }
}

// ---------------------------------------------------------------------------
// The compositor. One source, GCC vector extensions over 8 pixels of a tile
// row; compiled twice: for the x86-64 baseline (SSE2, two halves) and, for
// CPUs that have them (checked at run time), AVX2 + FMA. No -march flag, so
// the binary runs anywhere; the same code on both paths.

// Only always-inlined helpers take or return vectors, so the ABI note GCC
// gives for 32-byte vectors in baseline code (reported at the end of the
// file, hence not push/pop) does not apply.
#pragma GCC diagnostic ignored "-Wpsabi"
using V8f = float __attribute__((vector_size(32)));
using V8i = int32_t __attribute__((vector_size(32)));
#define GEOALIGN_INLINE inline __attribute__((always_inline))

GEOALIGN_INLINE V8f Splat8(float x) { return V8f{x, x, x, x, x, x, x, x}; }
GEOALIGN_INLINE V8i Splat8i(int32_t x) { return V8i{x, x, x, x, x, x, x, x}; }

// exp(x) for x <= 0 (Cephes expf: x = n ln2 + r, |r| <= ln2 / 2, degree-7
// polynomial, 2^n into the exponent): within 2 ulp of exp for x >= -87;
// under that it returns about 0 (only lanes far below the 1/255 cut).
GEOALIGN_INLINE V8f ExpNonPositive(V8f x) {
  x = x < Splat8(-87.0f) ? Splat8(-87.0f) : x;
  const V8f magic = Splat8(12582912.0f);  // 1.5 * 2^23: adding it rounds to an integer
  const V8f t = x * Splat8(1.44269504088896341f) + magic;
  const V8f n = t - magic;
  const V8i ni = (V8i)t - (V8i)magic;  // vector casts reinterpret the bits
  V8f r = x - n * Splat8(0.693359375f);
  r = r - n * Splat8(-2.12194440e-4f);
  V8f p = Splat8(1.9875691500e-4f);
  p = p * r + Splat8(1.3981999507e-3f);
  p = p * r + Splat8(8.3334519073e-3f);
  p = p * r + Splat8(4.1665795894e-2f);
  p = p * r + Splat8(1.6666665459e-1f);
  p = p * r + Splat8(5.0000001201e-1f);
  p = p * (r * r) + r + Splat8(1.0f);
  return (V8f)((V8i)p + (ni << 23));
}

GEOALIGN_INLINE int32_t Sum8(V8i v) {
  int32_t s = 0;
  for (int i = 0; i < 8; ++i) s += v[i];
  return s;
}

struct TileCounters {
  int64_t evaluations = 0;
  int64_t blended = 0;
  char pad[48];  // one cache line per thread
};

// Composites one tile from its splat indices in depth order (a pure
// function of them): for each splat, for each of its pixel rows in the tile,
// the row's 8-pixel chunks of its box:
//   alpha = min(0.99, opacity exp(power)) where power >= power_cut (and
//   alpha >= 1/255); a pixel whose transmittance would fall under 1e-4 ends
//   (that splat not added); else C += rgb alpha T, T *= 1 - alpha.
GEOALIGN_INLINE void CompositeTileImpl(const Projected* proj, const uint32_t* ids, size_t num_ids,
                                       int tx0, int ty0, int tw, int th, const float background[3],
                                       RgbaImageF* image, TileCounters* counters) {
  constexpr int kChunks = kTile * kTile / 8;  // two 8-pixel chunks per tile row
  V8f trans[kChunks], red[kChunks], green[kChunks], blue[kChunks];
  V8i done[kChunks];
  bool chunk_done[kChunks] = {};  // all 8 lanes ended: the chunk is skipped
  for (int c = 0; c < kChunks; ++c) {
    trans[c] = Splat8(1.0f);
    red[c] = green[c] = blue[c] = Splat8(0.0f);
    done[c] = Splat8i(0);
  }
  V8i evaluations = Splat8i(0), blended = Splat8i(0);
  const V8i lane_i = {0, 1, 2, 3, 4, 5, 6, 7};
  const V8f lane_f = {0, 1, 2, 3, 4, 5, 6, 7};
  int remaining = tw * th;
  const int tx1 = tx0 + tw - 1, ty1 = ty0 + th - 1;
  constexpr size_t kPrefetch = 8;
  for (size_t e = 0; e < num_ids && remaining > 0; ++e) {
    if (e + kPrefetch < num_ids) __builtin_prefetch(&proj[ids[e + kPrefetch]]);
    const Projected& s = proj[ids[e]];
    const int bx0 = std::max<int>(s.x0, tx0), bx1 = std::min<int>(s.x1, tx1);
    const int y0 = std::max<int>(s.y0, ty0), y1 = std::min<int>(s.y1, ty1);
    const V8f cut = Splat8(s.power_cut), opacity = Splat8(s.opacity);
    const V8f half_ca = Splat8(-0.5f * s.ca);
    const V8f sr = Splat8(s.rgb[0]), sg = Splat8(s.rgb[1]), sb = Splat8(s.rgb[2]);
    V8i ended = Splat8i(0);
    for (int y = y0; y <= y1; ++y) {
      const float dy = static_cast<float>(y) - s.v;
      // The row's chunks of the box: the lanes outside the ellipse fail the
      // power cut below (the ellipse q <= r2 is power >= power_cut), so the
      // row's exact span (a square root, two roundings) is not worth its
      // cost: 0.73 -> 0.63 s composite at 1M splats, the same evaluations.
      const int x0 = bx0 - tx0, x1 = bx1 - tx0;
      // power = -0.5 (ca dx^2 + cc dy^2) - cb dx dy = (-0.5 ca dx - cb dy) dx - 0.5 cc dy^2.
      const V8f row_b = Splat8(-s.cb * dy), row_c = Splat8(-0.5f * s.cc * dy * dy);
      const int row = (y - ty0) * 2;
      for (int h = x0 >> 3; h <= (x1 >> 3); ++h) {
        const int c = row + h;
        if (chunk_done[c]) continue;
        const V8i lx = lane_i + Splat8i(h * 8);
        V8i m = (lx >= Splat8i(x0)) & (lx <= Splat8i(x1)) & ~done[c];
        const V8f dx = lane_f + Splat8(static_cast<float>(tx0 + h * 8) - s.u);
        const V8f power = (half_ca * dx + row_b) * dx + row_c;
        m &= power >= cut;  // alpha < 1/255 without the exp
        evaluations -= m;
        const V8f g = opacity * ExpNonPositive(power);
        const V8f alpha = g < Splat8(kMaxAlpha) ? g : Splat8(kMaxAlpha);
        m &= alpha >= Splat8(kMinAlpha);
        const V8f t = trans[c];
        const V8f test_t = t * (Splat8(1.0f) - alpha);
        const V8i end = m & (test_t < Splat8(kMinTransmittance));
        const V8i blend = m & ~end;
        done[c] |= end;
        ended -= end;
        blended -= blend;
        const V8f w = blend ? alpha * t : Splat8(0.0f);
        red[c] += sr * w;
        green[c] += sg * w;
        blue[c] += sb * w;
        trans[c] = blend ? test_t : t;
      }
    }
    const int num_ended = Sum8(ended);
    if (num_ended > 0) {
      remaining -= num_ended;
      for (int y = y0; y <= y1; ++y) {
        for (int h = (bx0 - tx0) >> 3; h <= (bx1 - tx0) >> 3; ++h) {
          const int c = (y - ty0) * 2 + h;
          chunk_done[c] = Sum8(done[c]) == -8;
        }
      }
    }
  }
  for (int y = 0; y < th; ++y) {
    float* out = image->Pixel(tx0, ty0 + y);
    for (int x = 0; x < tw; ++x) {
      const int c = y * 2 + (x >> 3), l = x & 7;
      const float t = trans[c][l];
      out[4 * x + 0] = red[c][l] + t * background[0];
      out[4 * x + 1] = green[c][l] + t * background[1];
      out[4 * x + 2] = blue[c][l] + t * background[2];
      out[4 * x + 3] = 1.0f - t;
    }
  }
  counters->evaluations += Sum8(evaluations);
  counters->blended += Sum8(blended);
}

using CompositeTileFn = void (*)(const Projected*, const uint32_t*, size_t, int, int, int, int,
                                 const float*, RgbaImageF*, TileCounters*);

void CompositeTileBaseline(const Projected* proj, const uint32_t* ids, size_t num_ids, int tx0,
                           int ty0, int tw, int th, const float background[3], RgbaImageF* image,
                           TileCounters* counters) {
  CompositeTileImpl(proj, ids, num_ids, tx0, ty0, tw, th, background, image, counters);
}

#if defined(__GNUC__) && (defined(__x86_64__) || defined(__i386__))
#define GEOALIGN_HAVE_AVX2_KERNEL 1
__attribute__((target("avx2,fma"))) void CompositeTileAvx2(
    const Projected* proj, const uint32_t* ids, size_t num_ids, int tx0, int ty0, int tw, int th,
    const float background[3], RgbaImageF* image, TileCounters* counters) {
  CompositeTileImpl(proj, ids, num_ids, tx0, ty0, tw, th, background, image, counters);
}
#endif

// The kernel for this CPU (or the baseline one when asked).
CompositeTileFn ChooseKernel(bool allow_cpu_dispatch, std::string* name) {
#ifdef GEOALIGN_HAVE_AVX2_KERNEL
  static const bool has_avx2 = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  if (allow_cpu_dispatch && has_avx2) {
    *name = "avx2+fma";
    return CompositeTileAvx2;
  }
#endif
  *name = "baseline";
  return CompositeTileBaseline;
}

// The visible splats' records in one global depth order (ties by splat
// index): (depth | index) keys sorted in parts on the threads, then merged,
// then the records gathered in that order (one pass of random reads), so
// that binning reads them in sequence. Frees `proj`; `peak_bytes` receives
// the buffers' peak during the reordering.
std::vector<Projected> SortByDepth(std::vector<Projected>* proj, int num_threads_option,
                                   int num_threads, int64_t* peak_bytes) {
  const int64_t n = static_cast<int64_t>(proj->size());
  std::vector<uint64_t> order;
  order.reserve(static_cast<size_t>(n));
  for (int64_t i = 0; i < n; ++i) {
    if ((*proj)[i].x0 > (*proj)[i].x1) continue;
    order.push_back((static_cast<uint64_t>(SortableBits((*proj)[i].depth)) << 32) |
                    static_cast<uint64_t>(i));
  }
  const int64_t nv = static_cast<int64_t>(order.size());
  const int64_t parts = std::clamp<int64_t>(nv / 65536, 1, num_threads);
  std::vector<int64_t> bound(parts + 1);
  for (int64_t p = 0; p <= parts; ++p) bound[p] = nv * p / parts;
  ParallelFor(
      0, parts,
      [&](int64_t p, int) { std::sort(order.data() + bound[p], order.data() + bound[p + 1]); },
      num_threads_option);
  for (int64_t step = 1; step < parts; step *= 2) {
    for (int64_t p = 0; p + step < parts; p += 2 * step) {
      const int64_t end = bound[std::min(parts, p + 2 * step)];
      std::inplace_merge(order.data() + bound[p], order.data() + bound[p + step],
                         order.data() + end);
    }
  }
  std::vector<Projected> sorted;
  ResizeOnHugePages(&sorted, static_cast<size_t>(nv));
  ParallelFor(
      0, (nv + 4095) / 4096,
      [&](int64_t b, int) {
        const int64_t end = std::min(nv, (b + 1) * 4096);
        for (int64_t r = b * 4096; r < end; ++r)
          sorted[r] = (*proj)[static_cast<uint32_t>(order[r])];
      },
      num_threads_option);
  *peak_bytes = static_cast<int64_t>((proj->size() + sorted.size()) * sizeof(Projected) +
                                     order.size() * sizeof(uint64_t));
  std::vector<Projected>().swap(*proj);
  return sorted;
}

// The footprint cap (SplatRenderOptions::huge_view_fraction): in depth order,
// huge splats past the work budget are removed (the order of the rest kept).
void ClipHugeSplats(const SplatRenderOptions& options, int64_t view_px,
                    std::vector<Projected>* sorted, SplatRenderReport* report) {
  const double huge_px = options.huge_view_fraction * static_cast<double>(view_px);
  int64_t huge_work = 0;
  size_t kept = 0;
  for (size_t i = 0; i < sorted->size(); ++i) {
    const Projected& s = (*sorted)[i];
    const int64_t area = (int64_t{s.x1} - s.x0 + 1) * (int64_t{s.y1} - s.y0 + 1);
    if (static_cast<double>(area) > huge_px) {
      ++report->num_huge;
      if (huge_work + area > options.max_huge_work_px) {
        ++report->num_clipped;
        continue;
      }
      huge_work += area;
    }
    if (kept != i) (*sorted)[kept] = s;
    ++kept;
  }
  sorted->resize(kept);
}

// Every tile's list of splat ranks (in the depth order): tile t's entries
// are entries[tile_start[t] .. tile_start[t + 1]).
struct TileLists {
  std::vector<uint64_t> tile_start;
  std::vector<uint32_t> entries;
  size_t cursor_size = 0;  // entries of the per-chunk cursors (for work_bytes)
};

// Binning in depth order: per chunk of the order, per tile counts; then
// cursors; then the ranks. Each tile's list comes out in depth order, so
// tiles need no sort.
TileLists BinIntoTiles(const std::vector<Projected>& sorted, int ntx, int nty,
                       int num_threads_option) {
  const int64_t nv = static_cast<int64_t>(sorted.size());
  const size_t ntiles = static_cast<size_t>(ntx) * nty;
  const int64_t nchunks = std::clamp<int64_t>(nv / 16384, 1, 64);
  const int64_t chunk = (nv + nchunks - 1) / nchunks;
  std::vector<uint32_t> cursor(static_cast<size_t>(nchunks) * ntiles, 0);
  ParallelFor(
      0, nchunks,
      [&](int64_t c, int) {
        uint32_t* counts = &cursor[static_cast<size_t>(c) * ntiles];
        const int64_t end = std::min(nv, (c + 1) * chunk);
        for (int64_t r = c * chunk; r < end; ++r) {
          if ((r & 4095) == 0) ThrowIfInterrupted("binning the splats");
          ForEachTile(sorted[r], ntx, [&](int t) { ++counts[t]; });
        }
      },
      num_threads_option);
  // Cursors: tile t's entries start at tile_start[t]; chunk c's at the sum
  // of the counts of the chunks before it.
  TileLists lists;
  std::vector<uint64_t>& tile_start = lists.tile_start;
  tile_start.assign(ntiles + 1, 0);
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
  ResizeOnHugePages(&lists.entries, total);
  ParallelFor(
      0, nchunks,
      [&](int64_t c, int) {
        uint32_t* cur = &cursor[static_cast<size_t>(c) * ntiles];
        const int64_t end = std::min(nv, (c + 1) * chunk);
        for (int64_t r = c * chunk; r < end; ++r) {
          if ((r & 4095) == 0) ThrowIfInterrupted("binning the splats");
          const uint32_t rank = static_cast<uint32_t>(r);
          ForEachTile(sorted[r], ntx, [&](int t) { lists.entries[cur[t]++] = rank; });
        }
      },
      num_threads_option);
  lists.cursor_size = cursor.size();
  return lists;
}

// The tiles in parallel, each composited from its list (every pixel written).
void CompositeTiles(CompositeTileFn composite, const std::vector<Projected>& sorted,
                    const TileLists& lists, int ntx, int width, int height,
                    const SplatRenderOptions& options, std::vector<TileCounters>* counters,
                    RgbaImageF* image) {
  image->width = width;
  image->height = height;
  ResizeOnHugePages(&image->data, static_cast<size_t>(width) * height * 4);  // all written
  const float background[3] = {options.background[0], options.background[1], options.background[2]};
  const std::vector<uint64_t>& tile_start = lists.tile_start;
  ParallelFor(
      0, static_cast<int64_t>(tile_start.size() - 1),
      [&](int64_t t, int thread) {
        const int tx = static_cast<int>(t % ntx), ty = static_cast<int>(t / ntx);
        const int x0 = tx * kTile, y0 = ty * kTile;
        composite(sorted.data(), lists.entries.data() + tile_start[t],
                  tile_start[t + 1] - tile_start[t], x0, y0, std::min(kTile, width - x0),
                  std::min(kTile, height - y0), background, image, &(*counters)[thread]);
      },
      options.num_threads, 4);
}

template <typename Projection>
SplatRenderReport Render(const GaussianSplats& splats, const Projection& projection, int width,
                         int height, const SplatRenderOptions& options, RgbaImageF* image) {
  SplatRenderReport report;
  report.num_splats = static_cast<int64_t>(splats.size());
  const CompositeTileFn composite = ChooseKernel(options.cpu_dispatch, &report.kernel);
  const int num_threads = EffectiveNumThreads(options.num_threads);
  Stopwatch watch;
  std::vector<Projected> proj;
  ProjectSplats(splats, projection, width, height, options, &proj);
  report.preprocess_s = watch.Seconds();
  watch.Restart();
  int64_t peak_sort_bytes = 0;
  std::vector<Projected> sorted =
      SortByDepth(&proj, options.num_threads, num_threads, &peak_sort_bytes);
  ClipHugeSplats(options, static_cast<int64_t>(width) * height, &sorted, &report);
  report.sort_s = watch.Seconds();
  watch.Restart();
  const int ntx = (width + kTile - 1) / kTile, nty = (height + kTile - 1) / kTile;
  const TileLists lists = BinIntoTiles(sorted, ntx, nty, options.num_threads);
  report.binning_s = watch.Seconds();
  watch.Restart();
  std::vector<TileCounters> counters(num_threads);
  CompositeTiles(composite, sorted, lists, ntx, width, height, options, &counters, image);
  report.composite_s = watch.Seconds();

  report.num_visible = static_cast<int64_t>(sorted.size()) + report.num_clipped;
  for (const TileCounters& c : counters) {
    report.num_evaluations += c.evaluations;
    report.num_blended += c.blended;
  }
  report.num_tile_entries = static_cast<int64_t>(lists.entries.size());
  // The peak of the rasterizer's own buffers: during the reordering, or
  // while the tiles are composited.
  report.work_bytes = std::max<int64_t>(
      peak_sort_bytes, static_cast<int64_t>(sorted.size() * sizeof(Projected) +
                                            lists.entries.size() * sizeof(uint32_t) +
                                            lists.cursor_size * sizeof(uint32_t) +
                                            lists.tile_start.size() * sizeof(uint64_t)));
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
  if (!(huge_view_fraction > 0 && huge_view_fraction <= 1)) {
    return *error = "huge_view_fraction must be in (0, 1]", false;
  }
  if (max_huge_work_px < 0) return *error = "max_huge_work_px must be >= 0", false;
  return true;
}

Eigen::Vector3f EvalShColor(int degree, const float* sh, const Eigen::Vector3f& dir) {
  float basis[16], rgb[3];
  ShBasis(std::clamp(degree, 0, 3), dir.x(), dir.y(), dir.z(), basis);
  ShDot(std::clamp(degree, 0, 3), basis, sh, rgb);
  return Eigen::Vector3f(rgb[0] + 0.5f, rgb[1] + 0.5f, rgb[2] + 0.5f);
}

ImageU8 ToRgbaU8(const RgbaImageF& image, int num_threads) {
  ImageU8 out(image.width, image.height, 4);
  const size_t row = static_cast<size_t>(image.width) * 4;
  ParallelFor(
      0, image.height,
      [&](int64_t y, int) {
        for (size_t i = static_cast<size_t>(y) * row; i < static_cast<size_t>(y + 1) * row; ++i) {
          const float v = std::clamp(image.data[i], 0.0f, 1.0f);
          out.data[i] = static_cast<uint8_t>(std::lround(v * 255.0f));
        }
      },
      num_threads, 64);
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
