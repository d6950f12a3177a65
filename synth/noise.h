#pragma once
// Seeded procedural noise for the synthetic world: hashing, 2D value and
// gradient noise, and fractal sums whose octaves fade out below a footprint
// (so a texture is band-limited to what a pixel can show: no aliasing, the
// same detail seen from every photo).

#include <cmath>
#include <cstdint>

namespace geoalign {

// A 64-bit mix (splitmix64 finaliser).
inline uint64_t HashU64(uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}
inline uint64_t HashCombine(uint64_t a, uint64_t b) {
  return HashU64(a ^ (HashU64(b) + 0x632BE59BD9B4E019ull));
}
// Uniform in [0, 1) from a hash.
inline double HashUnit(uint64_t h) {
  return static_cast<double>(h >> 11) * (1.0 / 9007199254740992.0);
}
inline double HashUnit2(uint64_t seed, int64_t i, int64_t j) {
  return HashUnit(
      HashCombine(HashCombine(seed, static_cast<uint64_t>(i)), static_cast<uint64_t>(j)));
}

// Gradient (Perlin-style) noise in about [-1, 1], period 1 lattice.
double GradientNoise2(uint64_t seed, double x, double y);
// Value noise in [0, 1].
double ValueNoise2(uint64_t seed, double x, double y);

// Fractal sum of gradient noise: octaves from `base_period_m` halving down to
// `min_period_m`; an octave whose period is under 4 * footprint_m fades out
// (fully gone at 2 * footprint_m). Result in about [-1, 1].
double Fbm2(uint64_t seed, double x, double y, double base_period_m, double min_period_m,
            double footprint_m, double gain = 0.55);

// Smooth step and fade weight of a feature of size `period` seen with a
// pixel footprint: 1 when period >= 4 * footprint, 0 at <= 2 * footprint.
inline double DetailWeight(double period, double footprint) {
  const double t = (period / std::max(footprint, 1e-9) - 2.0) / 2.0;
  if (t <= 0) return 0;
  if (t >= 1) return 1;
  return t * t * (3 - 2 * t);
}
inline double SmoothStep(double e0, double e1, double x) {
  double t = (x - e0) / (e1 - e0);
  t = t < 0 ? 0 : (t > 1 ? 1 : t);
  return t * t * (3 - 2 * t);
}

}  // namespace geoalign
