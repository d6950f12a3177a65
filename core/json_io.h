#pragma once
// JSON helpers (nlohmann::json): files, and Eigen matrices as lists of rows
// (contract.md).

#include <filesystem>
#include <string>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "core/transforms.h"

namespace geoalign {

using Json = nlohmann::ordered_json;

// Throws Error(kBadInput) naming the file when unreadable or not JSON.
Json ReadJsonFile(const std::filesystem::path& path);
// Pretty-printed, written atomically.
void WriteJsonFileAtomic(const std::filesystem::path& path, const Json& json);

// [[row0...], [row1...], ...]
Json JsonFromMatrix(const Eigen::MatrixXd& m);
// Throws std::invalid_argument with `what` when the shape or values are wrong;
// callers reading a file turn that into BadInput naming it.
Eigen::MatrixXd MatrixFromJson(const Json& j, int rows, int cols, const std::string& what);

// Field access for files: throws std::invalid_argument("missing field 'key'").
const Json& RequireField(const Json& j, const std::string& key);

// A Sim3 as {"scale", "rotation" (3x3 list of rows), "translation" [x, y, z]}
// (georef.json, reconstruct.json's gps_prior). Sim3FromJson throws
// std::invalid_argument prefixed with `what`.
Json JsonFromSim3(const Sim3& s);
Sim3 Sim3FromJson(const Json& j, const std::string& what);
// A Sim2 as its 2x3 matrix (REG.json's satellite_from_query). Sim2FromJson
// throws std::invalid_argument (naming `what`) for a wrong shape or a matrix
// that is not a similarity within `tolerance` (relative).
Json JsonFromSim2(const Sim2& s);
Sim2 Sim2FromJson(const Json& j, const std::string& what, double tolerance = 1e-6);

// Finite number field: throws std::invalid_argument naming the key.
double NumberField(const Json& j, const std::string& key);

}  // namespace geoalign
