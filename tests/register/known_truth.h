#pragma once
// Known-truth similarities of the register tests and benches (no gtest here).
#include <algorithm>

#include <Eigen/Core>

#include "core/transforms.h"

namespace geoalign {

// satellite_from_query with the query centre landing on `centre`.
inline Sim2 Truth(double scale, double rotation_deg_ccw, const Eigen::Vector2d& centre, int qw,
                  int qh) {
  Sim2 s(scale, RadFromDeg(-rotation_deg_ccw), Eigen::Vector2d::Zero());
  s.translation = centre - s * Eigen::Vector2d((qw - 1) / 2.0, (qh - 1) / 2.0);
  return s;
}

// The largest distance between a and b at the query's corners and centre.
inline double MaxCornerError(const Sim2& a, const Sim2& b, int qw, int qh) {
  double e = 0;
  for (const Eigen::Vector2d& p :
       {Eigen::Vector2d(0, 0), Eigen::Vector2d(qw - 1, 0), Eigen::Vector2d(0, qh - 1),
        Eigen::Vector2d(qw - 1, qh - 1), Eigen::Vector2d((qw - 1) / 2.0, (qh - 1) / 2.0)}) {
    e = std::max(e, (a * p - b * p).norm());
  }
  return e;
}

}  // namespace geoalign
