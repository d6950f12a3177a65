// The up-front check of the satellite raster against the photos' GPS
// (georef/gps_coverage.h): `run` from the photos' EXIF, `georef` from the
// workspace's reconstruct.json, before any stage spends a minute.
#include "core/json_io.h"
#include "core/log.h"
#include "pipeline/pipeline_stages.h"
#include "reconstruct/exif.h"
#include "reconstruct/gps_prior.h"

namespace geoalign {

namespace fs = std::filesystem;

std::vector<GpsPosition> GpsOfPhotos(const std::vector<fs::path>& photos) {
  std::vector<GpsPosition> out;
  for (const fs::path& p : photos) {
    std::string error;
    const std::optional<ImageMetadata> m = ReadImageMetadata(p, &error);
    if (m && m->gps) {
      out.push_back({p.filename().string(), LatLon{m->gps->latitude_deg, m->gps->longitude_deg}});
    }
  }
  return out;
}

std::vector<GpsPosition> GpsOfWorkspace(const fs::path& ws) {
  std::vector<GpsPosition> out;
  const fs::path reconstruct_json = ws / "reconstruct.json";
  std::error_code ec;
  if (!fs::exists(reconstruct_json, ec)) return out;
  try {
    // GPS the reconstruction found unusable (no prior) is not used by the
    // registration either: nothing to check.
    if (!ReadGpsPriorJson(reconstruct_json.string())) return out;
    const Json rec = ReadJsonFile(reconstruct_json);
    for (const Json& im : rec.at("images")) {
      const Json& gps = im.at("gps");
      if (!gps.is_object()) continue;
      out.push_back(
          {im.value("name", ""), LatLon{gps.at("lat").get<double>(), gps.at("lon").get<double>()}});
    }
  } catch (const std::exception&) {
    out.clear();  // the stages that read the file report what is wrong with it
  }
  return out;
}

void CheckSatelliteCoversPhotos(const GeoRaster& raster, const std::vector<GpsPosition>& positions,
                                std::vector<std::string>* warnings) {
  const std::string warning = CheckRasterCoversGps(raster, positions);
  if (warning.empty()) return;
  LogWarning(warning);
  warnings->push_back(warning);
}

}  // namespace geoalign
