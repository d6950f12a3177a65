#include "synth/noise.h"

#include <algorithm>

namespace geoalign {
namespace {

inline double Fade(double t) { return t * t * t * (t * (t * 6 - 15) + 10); }

inline double Grad(uint64_t seed, int64_t i, int64_t j, double dx, double dy) {
  const uint64_t h =
      HashCombine(HashCombine(seed, static_cast<uint64_t>(i)), static_cast<uint64_t>(j));
  // 16 directions on the unit circle.
  static const double kDirs[16][2] = {
      {1, 0},  {0.92388, 0.38268},   {0.70711, 0.70711},   {0.38268, 0.92388},
      {0, 1},  {-0.38268, 0.92388},  {-0.70711, 0.70711},  {-0.92388, 0.38268},
      {-1, 0}, {-0.92388, -0.38268}, {-0.70711, -0.70711}, {-0.38268, -0.92388},
      {0, -1}, {0.38268, -0.92388},  {0.70711, -0.70711},  {0.92388, -0.38268}};
  const double* g = kDirs[h & 15];
  return g[0] * dx + g[1] * dy;
}

}  // namespace

double GradientNoise2(uint64_t seed, double x, double y) {
  const double fx = std::floor(x), fy = std::floor(y);
  const int64_t i = static_cast<int64_t>(fx), j = static_cast<int64_t>(fy);
  const double dx = x - fx, dy = y - fy;
  const double u = Fade(dx), v = Fade(dy);
  const double n00 = Grad(seed, i, j, dx, dy);
  const double n10 = Grad(seed, i + 1, j, dx - 1, dy);
  const double n01 = Grad(seed, i, j + 1, dx, dy - 1);
  const double n11 = Grad(seed, i + 1, j + 1, dx - 1, dy - 1);
  const double nx0 = n00 + u * (n10 - n00), nx1 = n01 + u * (n11 - n01);
  return 1.41421356 * (nx0 + v * (nx1 - nx0));
}

double ValueNoise2(uint64_t seed, double x, double y) {
  const double fx = std::floor(x), fy = std::floor(y);
  const int64_t i = static_cast<int64_t>(fx), j = static_cast<int64_t>(fy);
  const double u = Fade(x - fx), v = Fade(y - fy);
  const double a = HashUnit2(seed, i, j), b = HashUnit2(seed, i + 1, j);
  const double c = HashUnit2(seed, i, j + 1), d = HashUnit2(seed, i + 1, j + 1);
  const double x0 = a + u * (b - a), x1 = c + u * (d - c);
  return x0 + v * (x1 - x0);
}

double Fbm2(uint64_t seed, double x, double y, double base_period_m, double min_period_m,
            double footprint_m, double gain) {
  double sum = 0, norm = 0, amplitude = 1;
  double period = base_period_m;
  int octave = 0;
  while (period >= min_period_m * 0.999 && octave < 16) {
    const double w = DetailWeight(period, footprint_m);
    if (w <= 0) break;  // finer octaves are all gone too
    // Rotate each octave a little to hide the lattice.
    const double c = 0.8, s = 0.6;
    const double rx = (c * x - s * y) / period + octave * 17.31;
    const double ry = (s * x + c * y) / period - octave * 9.17;
    sum += w * amplitude * GradientNoise2(HashCombine(seed, octave), rx, ry);
    norm += amplitude;
    amplitude *= gain;
    period *= 0.5;
    ++octave;
    x += 3.7;
  }
  // Normalise by the full (unfaded) amplitude so contrast fades, not rises.
  while (period >= min_period_m * 0.999 && octave < 16) {
    norm += amplitude;
    amplitude *= gain;
    period *= 0.5;
    ++octave;
  }
  return norm > 0 ? sum / norm * 1.6 : 0.0;
}

}  // namespace geoalign
