#pragma once
// REG.json (contract.md, `geoalign register`) and the overlay picture beside it.

#include <filesystem>
#include <string>

#include "core/json_io.h"
#include "georef/raster.h"
#include "register/register.h"

namespace geoalign {

// "dir/REG.json" -> "dir/REG.overlay.jpg".
std::filesystem::path OverlayPathFor(const std::filesystem::path& reg_json);

// The contract's fields (status, reason, satellite_from_query, scale,
// rotation_deg, num_matches, num_inliers, inlier_ratio, confidence,
// residual_px, center {x, y, lat, lon, crs_x, crs_y, epsg}, hypotheses,
// time_s) plus diagnostics. A rejected report carries null for
// satellite_from_query and center: nothing is georeferenced.
Json RegistrationReportToJson(const RegistrationReport& report, const GeoRaster& satellite);

// REG.json's "options": the five fields `register` always wrote (feature,
// rotation_steps, dense_refine, dense_search, min_confidence), first and
// unchanged, then every other effective option (register/options.h
// RegisterOptionsToJson, the nested stages as objects).
Json RegisterOptionsJson(const RegisterOptions& options);

// REG.json's "index_cache": what the satellite index cache did (folder, key,
// hits, entries built and rebuilt, build and load seconds, bytes).
Json IndexCacheReportToJson(const IndexCacheReport& report);

// Writes the overlay (JPEG, atomically); returns false when there is nothing to draw.
bool WriteRegistrationOverlay(const std::filesystem::path& path, const ImageU8& query,
                              const ImageU8& query_mask, const RasterSource& satellite,
                              const RegistrationReport& report);

}  // namespace geoalign
