#pragma once
// The overlay picture of a registration: the satellite crop around the
// footprint, the query warped onto it (half transparent), the footprint
// outline and the inlier correspondences.

#include <vector>

#include <opencv2/core.hpp>

#include "core/image.h"
#include "core/transforms.h"
#include "register/register.h"

namespace geoalign {

// BGR, longer side at most `max_px`. `ok` picks the colours (green / red).
cv::Mat RenderRegistrationOverlay(const ImageU8& query, const ImageU8& query_mask,
                                  const RasterSource& satellite, const Sim2& satellite_from_query,
                                  const std::vector<Correspondence>& inliers, bool ok,
                                  int max_px = 1400);

}  // namespace geoalign
