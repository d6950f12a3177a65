#pragma once
// The outputs of `geoalign locate` (contract.md), each written atomically:
//   DIR/locations.csv      image,status,lat,lon,alt_m,yaw_deg,pitch_deg,roll_deg,sigma_m,
//                          confidence,prior_shift_m (capture order; empty fields where none)
//   DIR/locations.geojson  one Point feature per photo (null geometry without a fix), same fields
//   DIR/locate.json        per photo: registration report, pose, priors, timings; the options
//   DIR/report.html        the track on a crop of the raster (prior -> fix), a table with
//                          each photo's overlay thumbnail (self-contained: images inline;
//                          pipeline/html.h is above this layer; escaping and base64 are
//                          core/html_text.h)

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "core/json_io.h"
#include "georef/dem.h"
#include "georef/raster.h"
#include "locate/locate.h"
#include "locate/options.h"

namespace geoalign {

// The contract's header of locations.csv.
extern const char* const kLocationsCsvHeader;

std::string LocationsCsv(const LocateReport& report);
Json LocationsGeoJson(const LocateReport& report);
Json LocateOptionsToJson(const LocateOptions& options);
Json LocatedPhotoToJson(const LocatedPhoto& photo, const GeoRaster& satellite);
Json LocateReportToJson(const LocateReport& report, const GeoRaster& satellite,
                        const DemRaster* dem, const LocateOptions& options);
// The track on a crop of the raster around every prior and fix (RGB, longer
// side at most max_px): each prior window (red circle), the line from prior
// to fix (yellow), the fixes in capture order (green dots joined in cyan,
// numbered from 1). Empty when nothing has a position.
ImageU8 LocateTrackImage(const LocateReport& report, const GeoRaster& satellite, int max_px = 1200);

std::string LocateReportHtml(const LocateReport& report, const GeoRaster& satellite);

// What a later stage (run's export) reads back from locate.json: each photo's
// status and, when "ok", its fix.
struct LocateFix {
  std::string image, status, reason;
  double lat = 0, lon = 0;
  std::optional<double> alt_m;
  double yaw_deg = 0, sigma_m = 0;
  bool ok() const { return status == "ok"; }
};
// locate.json's one reader. Throws BadInput naming the file when it is
// missing, not JSON, or a photo lacks its fields.
std::vector<LocateFix> ReadLocateJson(const std::filesystem::path& path);

// Writes the four files into `out_dir` (created when missing). Throws BadInput
// naming a file that cannot be written.
void WriteLocateOutputs(const std::filesystem::path& out_dir, const LocateReport& report,
                        const GeoRaster& satellite, const DemRaster* dem,
                        const LocateOptions& options);

}  // namespace geoalign
