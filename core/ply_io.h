#pragma once
// PLY input/output for the project's scene types (core/scene.h).
//
// Reading accepts `format ascii 1.0`, `binary_little_endian 1.0` and
// `binary_big_endian 1.0`, any scalar property type (char/uchar/short/ushort/
// int/uint/float/double and their int8..float64 spellings), extra properties
// and elements (skipped). Every problem is a BadInput error (exit 3) whose
// message names the file and what is wrong: unknown format, missing
// properties, NaN/Inf values, wrong counts, truncated data.
//
// Large coordinates: a header line `comment offset X Y Z` is the scene's
// double-precision `origin` (world = origin + stored position). Readers set
// `origin` from it; writers emit it when `origin` is not zero. Other comment
// lines are returned/written verbatim (without the leading "comment ").
//
// Writers are atomic (core/file_util.h) and write binary little endian by
// default.
//
// Reading is interruptible (core/cancel.h): between the blocks of a binary
// element (about 8 MB each) and every 65536 rows of the others, a requested
// interruption throws Interrupted (a long read of a large model stops within
// a fraction of a second of SIGINT/SIGTERM).

#include <string>
#include <vector>

#include "core/scene.h"

namespace geoalign {

struct PlyWriteOptions {
  bool binary = true;             // binary_little_endian; false = ascii
  bool double_positions = false;  // x y z as double (points and meshes only)
  bool write_normals = true;      // splats: nx ny nz (zeros) as the reference writes them
  // Every combination is valid (double_positions is ignored for splats).
  bool IsValid(std::string* error) const;
};

// 3D Gaussian splats as the reference implementation writes them: x y z,
// [nx ny nz], f_dc_0..2, f_rest_0..(3*(K-1)-1) channel-major (the red
// coefficients 1..K-1, then green, then blue), opacity (logit), scale_0..2
// (log), rot_0..3 (w x y z). The SH degree (0..3) follows from the number of
// f_rest properties (0, 9, 24 or 45).
GaussianSplats ReadSplatsPly(const std::string& path, std::vector<std::string>* comments = nullptr);
void WriteSplatsPly(const std::string& path, const GaussianSplats& splats,
                    const std::vector<std::string>& comments = {},
                    const PlyWriteOptions& options = {});

// Coloured points: x y z [red green blue] [nx ny nz]. Colours may be uchar
// (0..255) or float/double (0..1, scaled to 0..255); a `track_length`
// property (uint) round-trips when present.
PointCloud ReadPointsPly(const std::string& path, std::vector<std::string>* comments = nullptr);
void WritePointsPly(const std::string& path, const PointCloud& cloud,
                    const std::vector<std::string>& comments = {},
                    const PlyWriteOptions& options = {});

// Triangle meshes: element vertex (x y z [red green blue]) and element face
// (a list property `vertex_indices` or `vertex_index`); polygons with more
// than three corners are split into a fan. Indices are checked against the
// vertex count.
TriangleMesh ReadMeshPly(const std::string& path, std::vector<std::string>* comments = nullptr);
void WriteMeshPly(const std::string& path, const TriangleMesh& mesh,
                  const std::vector<std::string>& comments = {},
                  const PlyWriteOptions& options = {});

}  // namespace geoalign
