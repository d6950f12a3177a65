#include "georef/gdal_util.h"

#include <cstdlib>
#include <mutex>

#include <gdal_priv.h>

namespace geoalign {

void EnsureGdalRegistered() {
  static std::once_flag once;
  std::call_once(once, [] {
    GDALAllRegister();
    // GDAL's block cache defaults to 5% of physical memory (1.2 GB on a 24 GiB
    // machine): registering against a 20000 x 20000 raster without overviews
    // filled it and peaked at 1.65 GB; with 256 MB, 0.85 GB and no slower
    // (bench_large_raster). Capped unless the user set GDAL_CACHEMAX.
    if (CPLGetConfigOption("GDAL_CACHEMAX", nullptr) == nullptr) {
      GDALSetCacheMax64(static_cast<GIntBig>(kGdalCacheBytes));
    }
  });
}

QuietGdalErrors::QuietGdalErrors() {
  CPLPushErrorHandler(CPLQuietErrorHandler);
  CPLErrorReset();
}

QuietGdalErrors::~QuietGdalErrors() { CPLPopErrorHandler(); }

std::string QuietGdalErrors::LastMessage(const std::string& fallback) const {
  const char* msg = CPLGetLastErrorMsg();
  if (msg == nullptr || *msg == '\0') return fallback;
  return msg;
}

int EpsgOf(const OGRSpatialReference& srs) {
  OGRSpatialReference copy(srs);
  const char* node = copy.IsProjected() ? "PROJCS" : (copy.IsGeographic() ? "GEOGCS" : nullptr);
  const char* code = copy.GetAuthorityCode(node);
  const char* name = copy.GetAuthorityName(node);
  if (code == nullptr || name == nullptr || std::string(name) != "EPSG") {
    QuietGdalErrors quiet;
    if (copy.AutoIdentifyEPSG() != OGRERR_NONE) {
      // Match against the EPSG database (e.g. ESRI WKT from a .prj).
      int n = 0;
      int* confidence = nullptr;
      OGRSpatialReferenceH* matches = copy.FindMatches(nullptr, &n, &confidence);
      int best = 0;
      if (matches && n > 0 && confidence[0] >= 90) {
        const OGRSpatialReference* m = OGRSpatialReference::FromHandle(matches[0]);
        const char* mc = m->GetAuthorityCode(nullptr);
        const char* mn = m->GetAuthorityName(nullptr);
        if (mc && mn && std::string(mn) == "EPSG") best = std::atoi(mc);
      }
      OSRFreeSRSArray(matches);
      CPLFree(confidence);
      return best;
    }
    code = copy.GetAuthorityCode(node);
    name = copy.GetAuthorityName(node);
  }
  if (code == nullptr || name == nullptr || std::string(name) != "EPSG") return 0;
  return std::atoi(code);
}

std::string Wkt2Of(const OGRSpatialReference& srs) {
  char* wkt = nullptr;
  const char* options[] = {"FORMAT=WKT2_2018", nullptr};
  srs.exportToWkt(&wkt, options);
  std::string out = wkt ? wkt : "";
  CPLFree(wkt);
  return out;
}

}  // namespace geoalign
