#pragma once
// JSON helpers (nlohmann::json): files, and Eigen matrices as lists of rows
// (contract.md).

#include <filesystem>
#include <string>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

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

}  // namespace geoalign
