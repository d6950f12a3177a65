#pragma once
// The stages of the pipeline (app/pipeline.h), each reading the previous
// stage's files from the workspace (docs/workspace.md) and writing its own.
// Each returns the figures the manifest and the report keep.

#include <filesystem>
#include <vector>

#include "core/json_io.h"
#include "core/nadir_view.h"
#include "georef/export.h"
#include "georef/georef.h"
#include "georef/gps_coverage.h"
#include "pipeline/pipeline.h"
#include "pipeline/report.h"

namespace geoalign {

Json ReconstructStageFigures(const ReconstructReport& report);

// The satellite raster against the photos' GPS, before any stage
// (pipeline/satellite_check.cc): the positions of the photos' EXIF GPS
// (`run`), or of WS/reconstruct.json's images when its GPS prior was usable
// (`georef`; none when it was not: the registration does not use that GPS).
std::vector<GpsPosition> GpsOfPhotos(const std::vector<std::filesystem::path>& photos);
std::vector<GpsPosition> GpsOfWorkspace(const std::filesystem::path& ws);
// Throws BadInput naming the raster when it does not cover the positions'
// area (georef/gps_coverage.h); logs and adds to `warnings` when only some
// positions lie outside it.
void CheckSatelliteCoversPhotos(const GeoRaster& raster, const std::vector<GpsPosition>& positions,
                                std::vector<std::string>* warnings);

Json RenderStageOptionsJson(const PipelineOptions& o);
// Renders the workspace's levelled model straight down into `png` (and the
// .json beside it) at `gsd` model units per pixel, the longer side kept within
// the render_follow bounds (gsd 0: render_long_side); returns the view and,
// when `figures` is given, the render's figures.
NadirView RenderWorkspaceNadir(const PipelineOptions& o, const std::filesystem::path& ws,
                               double gsd, const std::filesystem::path& png,
                               const ProgressCallback& progress, Json* figures);
// True when a render whose pixels cover this many satellite pixels is too far
// from the render_follow aim (and following is on): re-render.
bool RenderScaleOffAim(const PipelineOptions& o, double satellite_px_per_render_px);
Json RunRenderStage(const PipelineOptions& o, const std::filesystem::path& ws,
                    const ProgressCallback& progress);

Json RegisterStageOptionsJson(const PipelineOptions& o);
// Writes WS/register.json (and its overlay); throws NoAnswer when rejected.
Json RunRegisterStage(const PipelineOptions& o, const std::filesystem::path& satellite,
                      const std::filesystem::path& ws, const ProgressCallback& progress);

Json GeorefStageOptionsJson(const PipelineOptions& o);
// The georef library's options for the pipeline's.
GeorefOptions GeorefOptionsFor(const PipelineOptions& o);
// The georef stage's inputs through their owners' readers: level.json
// (reconstruct/), nadir.json (core/, frame "leveled"), REG.json (georef/) and,
// when `reconstruct_json` is given and exists, its GPS prior (reconstruct/).
// Each throws BadInput naming the file.
GeorefInputs ReadGeorefInputs(const std::string& level_json, const std::string& nadir_json,
                              const std::string& register_json,
                              const std::string& reconstruct_json = "");
Json RunGeorefStage(const PipelineOptions& o, const std::filesystem::path& satellite,
                    const std::filesystem::path& ws, const ProgressCallback& progress);

// The export's files; with_splats: also splats_geo.ply and splats.glb (when
// the render was of a splat model).
std::vector<std::filesystem::path> ExportOutputs(const std::filesystem::path& outputs_dir,
                                                 bool with_splats);
// georef.json's `splats` block: the splat file the render used, and where and
// in which CRS and offset run's export writes it.
Json SplatsGeorefJson(const std::string& splats_path, const GeorefResult& georef);
// The locate stage (pipeline/stage_locate.cc): the photos of the images
// folder that are not in the model, located on their own (locate/) with the
// model's camera, the georef's DEM or ground height and the georeferenced SfM
// cameras as anchors; writes WS/locate/.
Json LocateStageOptionsJson(const PipelineOptions& o);
Json RunLocateStage(const PipelineOptions& o, const std::filesystem::path& satellite,
                    const std::filesystem::path& ws, const ProgressCallback& progress);
// Without a reconstruction: every photo of `images_dir` located on its own
// (WS/locate/), and WS/outputs/cameras.{csv,geojson} of the fixes (source
// "photo"); nothing else is written.
Json LocateEveryPhoto(const PipelineOptions& o, const std::filesystem::path& images_dir,
                      const std::filesystem::path& satellite, const std::filesystem::path& ws,
                      const ProgressCallback& progress);
// The model's cameras in WS (source "sfm") and the "ok" fixes of a
// locate.json (source "photo"; none when the file is missing; `g`, when
// given, fills their enu).
std::vector<GeolocatedCamera> SfmCameras(const std::filesystem::path& ws, const GeorefResult& g);
std::vector<GeolocatedCamera> LocatedCameras(const std::filesystem::path& locate_json,
                                             const GeorefResult* g);
Json RunExportStage(const PipelineOptions& o, const std::filesystem::path& satellite,
                    const std::filesystem::path& ws, const ProgressCallback& progress);

// Fills the report's summary, registration and figures from what the
// workspace holds (whatever stage it reached).
void CompleteRunReport(const PipelineOptions& o, const std::filesystem::path& satellite,
                       const std::filesystem::path& ws, RunReport* report);

}  // namespace geoalign
