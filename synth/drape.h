#pragma once
// Draping a georeferenced raster over a synthetic world as its ground
// texture (`geoalign synth --texture`): the raster resampled onto the
// world's north-up grid, world = UTM grid metres of the site's zone minus
// the origin (synth/survey.h).

#include <Eigen/Core>

#include "georef/geodesy.h"
#include "georef/raster.h"
#include "synth/world.h"

namespace geoalign {

// The raster on the world's grid over [-half_extent, half_extent]^2 (metres) at
// `texel` metres per texel (row 0 the northern edge); `origin_en` is the
// world origin's UTM easting and northing in `zone`. Texels the raster does
// not cover stay black. Throws BadInput naming the raster when it does not
// cover the site.
DrapedTexture DrapeRaster(const GeoRaster& raster, const UtmZone& zone,
                          const Eigen::Vector2d& origin_en, double half_extent, double texel);

}  // namespace geoalign
