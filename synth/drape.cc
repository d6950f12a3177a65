#include "synth/drape.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "core/error.h"

namespace geoalign {

DrapedTexture DrapeRaster(const GeoRaster& raster, const UtmZone& zone,
                          const Eigen::Vector2d& origin_en, double half_extent, double texel) {
  DrapedTexture tex;
  const int n = static_cast<int>(std::ceil(2 * half_extent / texel));
  tex.texel_m = texel;
  tex.origin_x = -half_extent + texel / 2;
  tex.origin_y = half_extent - texel / 2;
  // Raster pixel of each texel: exact on a coarse lattice, bilinear in between
  // (the mapping is smooth at this scale).
  const int step = 16, m = n / step + 2;
  std::vector<Eigen::Vector2d> lattice(static_cast<size_t>(m) * m);
  Eigen::Vector2d lo(1e18, 1e18), hi(-1e18, -1e18);
  for (int j = 0; j < m; ++j) {
    for (int i = 0; i < m; ++i) {
      const Eigen::Vector2d en = origin_en + Eigen::Vector2d(tex.origin_x + i * step * texel,
                                                             tex.origin_y - j * step * texel);
      const Eigen::Vector2d ll = Wgs84FromUtm(en, zone);
      const Eigen::Vector2d px = raster.PixelFromCrs(raster.CrsFromWgs84(LatLon{ll.x(), ll.y()}));
      lattice[static_cast<size_t>(j) * m + i] = px;
      lo = lo.cwiseMin(px);
      hi = hi.cwiseMax(px);
    }
  }
  const int x0 = std::max(0, static_cast<int>(std::floor(lo.x())) - 1);
  const int y0 = std::max(0, static_cast<int>(std::floor(lo.y())) - 1);
  const int x1 = std::min(raster.Width(), static_cast<int>(std::ceil(hi.x())) + 2);
  const int y1 = std::min(raster.Height(), static_cast<int>(std::ceil(hi.y())) + 2);
  if (x1 - x0 < 2 || y1 - y0 < 2)
    throw BadInput(raster.path(), "the raster does not cover the site");
  const RasterWindow window = raster.Read(x0, y0, x1 - x0, y1 - y0, x1 - x0, y1 - y0);
  const ImageU8& src = window.image;
  tex.image = ImageU8(n, n, 3, 0);
  for (int y = 0; y < n; ++y) {
    for (int x = 0; x < n; ++x) {
      const double fi = static_cast<double>(x) / step, fj = static_cast<double>(y) / step;
      const int i0 = static_cast<int>(fi), j0 = static_cast<int>(fj);
      const double ai = fi - i0, aj = fj - j0;
      const auto& l = lattice;
      const Eigen::Vector2d px =
          (1 - aj) * ((1 - ai) * l[j0 * m + i0] + ai * l[j0 * m + i0 + 1]) +
          aj * ((1 - ai) * l[(j0 + 1) * m + i0] + ai * l[(j0 + 1) * m + i0 + 1]);
      const double sx = px.x() - x0, sy = px.y() - y0;
      if (sx < 0 || sy < 0 || sx > src.width - 1.001 || sy > src.height - 1.001) continue;
      const int ix = static_cast<int>(sx), iy = static_cast<int>(sy);
      const double ax = sx - ix, ay = sy - iy;
      for (int c = 0; c < 3; ++c) {
        const int cc = std::min(c, src.channels - 1);
        const double v =
            (1 - ay) * ((1 - ax) * src.Pixel(ix, iy)[cc] + ax * src.Pixel(ix + 1, iy)[cc]) +
            ay * ((1 - ax) * src.Pixel(ix, iy + 1)[cc] + ax * src.Pixel(ix + 1, iy + 1)[cc]);
        tex.image.Pixel(x, y)[c] = static_cast<uint8_t>(std::lround(v));
      }
    }
  }
  return tex;
}

}  // namespace geoalign
