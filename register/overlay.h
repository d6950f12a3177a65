#pragma once
// The overlay picture of a registration: the satellite crop around the
// footprint, the query warped onto it (half transparent), the footprint
// outline and the inlier correspondences.

#include <cstddef>  // core/image.h uses size_t
#include <vector>

#include "core/image.h"
#include "core/transforms.h"
#include "register/register.h"  // Correspondence

namespace geoalign {

// RGB (core's ImageU8: no OpenCV type for callers outside register/), longer
// side at most `max_px`; empty when there is nothing to draw. `ok` picks the colours (green / red).
ImageU8 RenderRegistrationOverlay(const ImageU8& query, const ImageU8& query_mask,
                                  const RasterSource& satellite, const Sim2& satellite_from_query,
                                  const std::vector<Correspondence>& inliers, bool ok,
                                  int max_px = 1400);

}  // namespace geoalign
