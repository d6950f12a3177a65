#pragma once
// The splats of a georeferenced workspace in the output CRS (`run`'s
// outputs/splats_geo.ply and outputs/splats.glb), written atomically.
//
// Positions are exact per splat (ENU -> WGS84 -> PROJ, z = ellipsoidal
// height, like model_geo.ply) minus georef.crs_offset; rotations, scales and
// the spherical harmonics follow the similarity crs_from_model (the CRS's
// local frame at the render centre): q' = R q, log-scale + log s, and the SH
// coefficients of degrees 1-3 rotated by R (georef/sh_rotation.h).

#include <string>
#include <vector>

#include "core/scene.h"
#include "georef/georef.h"

namespace geoalign {

// The splats of the model frame in the output CRS: origin = georef.crs_offset.
GaussianSplats SplatsInCrs(const GaussianSplats& splats_in_model, const GeorefResult& georef);

// splats_geo.ply: a 3DGS PLY as the reference implementation writes it
// (core/ply_io.h), `comment offset X Y Z` = georef.crs_offset, and a comment
// naming the CRS.
void WriteSplatsGeoPly(const std::string& path, const GaussianSplats& splats_in_crs,
                       const GeorefResult& georef);

// The glTF 2.0 binary (.glb) of splats in the CRS, through tinygltf: one
// POINTS primitive with the KHR_gaussian_splatting extension (kernel
// "ellipse"): POSITION (float VEC3, CRS minus offset, x east, y north, z up),
// COLOR_0 (float VEC4: 0.5 + C0 f_dc, clamped to 0..1; alpha = sigmoid of the
// opacity logit), KHR_gaussian_splatting:ROTATION (float VEC4, x y z w,
// unit), KHR_gaussian_splatting:SCALE (float VEC3, linear: exp of the log
// scales) and KHR_gaussian_splatting:SH_DEGREE_l_COEF_n (float VEC3, the
// 3DGS coefficients, RGB) for l = 1..degree. The node's matrix turns the
// CRS's z-up into glTF's y-up (x, z, -y). asset.extras: `crs` ("EPSG:N"),
// `epsg`, `crs_name`, `offset` [X, Y, Z] (world = offset + POSITION),
// `vertical` ("metres above the WGS84 ellipsoid"), `up_axis` ("z"),
// `sh_degree`, `generator`.
void WriteSplatsGlb(const std::string& path, const GaussianSplats& splats_in_crs,
                    const GeorefResult& georef);

// The names of the extension's attributes for a degree (POSITION, COLOR_0
// and the KHR_gaussian_splatting:* ones), in the writer's order.
std::vector<std::string> SplatGltfAttributeNames(int sh_degree);

}  // namespace geoalign
