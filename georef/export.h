#pragma once
// Exports of `geoalign run` (contract.md), written atomically:
// cameras.csv, cameras.geojson, footprint.geojson, ortho.tif, model_geo.ply.
// GeoJSON is RFC 7946: WGS84, positions [longitude, latitude(, height)].

#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/image.h"
#include "core/scene.h"
#include "georef/georef.h"
#include "georef/raster.h"

namespace geoalign {

struct GeolocatedCamera {
  std::string image;
  double lat = 0, lon = 0, alt_m = 0;  // camera centre, alt over the WGS84 ellipsoid
  double yaw_deg = 0;                  // compass bearing of the image's up direction on the ground
  Eigen::Vector3d enu = Eigen::Vector3d::Zero();  // in the georef's local ENU
  Eigen::Vector3d crs = Eigen::Vector3d::Zero();  // in the output CRS (exact), z = alt_m
  // Estimated 1-sigma horizontal error (m, radial RMS; GeorefUncertainty).
  double sigma_m = 0;
  // Where the row came from: "sfm" (the georeferenced reconstruction) or
  // "photo" (the photo located on its own, locate/).
  std::string source = "sfm";
};

// Compass bearing (degrees clockwise from north, [0, 360)) of a camera whose
// pose is given in an ENU frame: the horizontal part of (image up + viewing
// direction). For a nadir camera that is the image's up direction on the
// ground; for an oblique or horizontal camera, where it looks.
double CameraYawDeg(const Rigid3& cam_from_enu);

// The cameras' spread error the GPS measured (GeorefUncertainty::
// camera_spread_correction_rel) taken out of a camera centre of the levelled
// frame: its XY pulled by 1 / (1 + correction) about the spread's centre.
// GeolocateCameras and merge use it, so every cameras.csv agrees.
Eigen::Vector3d CorrectCameraSpread(const GeorefUncertainty& u, const Eigen::Vector3d& leveled);

// `images` posed in the model frame (the frame of crs_from_model); their
// centres corrected by CorrectCameraSpread.
std::vector<GeolocatedCamera> GeolocateCameras(const std::vector<PosedImage>& images,
                                               const GeorefResult& georef);

// Header `image,lat,lon,alt_m,yaw_deg,sigma_m,source`: the contract's five
// columns, then the estimated 1-sigma horizontal error and the row's source.
void WriteCamerasCsv(const std::string& path, const std::vector<GeolocatedCamera>& cameras);
// The one reader of cameras.csv (run's, merge's; also one written before
// sigma_m or source existed: sigma_m 0, source "sfm"): columns found by their
// header names (extra columns ignored), RFC 4180 quoting. Fills image, lat,
// lon, alt_m, yaw_deg, sigma_m and source (enu and crs stay zero). Throws
// BadInput naming the file when it is missing, has no contract header, or a
// row is malformed.
std::vector<GeolocatedCamera> ReadCamerasCsv(const std::string& path);
// A FeatureCollection of Points [lon, lat, alt] with image, alt_m, yaw_deg,
// sigma_m, source.
void WriteCamerasGeoJson(const std::string& path, const std::vector<GeolocatedCamera>& cameras);

// The rendered area on the ground (the render's outer pixel corners at leveled
// Z = 0), as (lat, lon), counter-clockwise as seen from above.
std::vector<LatLon> RenderFootprint(const NadirView& nadir, const GeorefResult& georef);
// A FeatureCollection with one Polygon (closed ring, counter-clockwise).
void WriteFootprintGeoJson(const std::string& path, const std::vector<LatLon>& ring,
                           const Json& properties = Json::object());

// The geotransform (pixel corners, GDAL convention) of a render of the
// leveled model in the output CRS: crs_from_leveled * (model_from_pixel, Z = 0).
// In general it is rotated (gt[2], gt[4] != 0): the render is not north-up.
GeoTransform OrthoGeoTransform(const NadirView& nadir, const GeorefResult& georef);
// The render (RGBA, alpha 0 = no data; or RGB) as a GeoTIFF in EPSG:georef.epsg
// (rotated geotransform, no resampling; options.north_up resamples to north-up).
void WriteOrthoTif(const std::string& path, const ImageU8& render, const NadirView& nadir,
                   const GeorefResult& georef, const GeoTiffWriteOptions& options = {});

// Points of the model frame written in the output CRS (exactly, per point;
// z = ellipsoidal height) minus georef.crs_offset (header `comment offset X Y
// Z`, through core/ply_io.h).
void WriteModelGeoPly(const std::string& path, const PointCloud& cloud_in_model,
                      const GeorefResult& georef);

}  // namespace geoalign
