#pragma once
// Numbers in messages and reports: fixed digits, so "0.12 deg" rather than
// std::to_string's "0.123457".
#include <cmath>
#include <cstdio>
#include <string>

namespace geoalign {

inline std::string FormatFixed(double value, int digits) {
  if (!std::isfinite(value)) return std::isnan(value) ? "nan" : (value > 0 ? "inf" : "-inf");
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "%.*f", digits, value);
  return buffer;
}

}  // namespace geoalign
