#include "core/json_io.h"

#include <cmath>
#include <stdexcept>

#include "core/error.h"
#include "core/file_util.h"

namespace geoalign {

Json ReadJsonFile(const std::filesystem::path& path) {
  const std::string text = ReadFileToString(path);
  try {
    return Json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    // parse_error, and out_of_range for a number too large for a double (1e5103).
    throw BadInput(path.string(), std::string("not valid JSON (") + e.what() + ")");
  }
}

void WriteJsonFileAtomic(const std::filesystem::path& path, const Json& json) {
  WriteFileAtomic(path, json.dump(2, ' ', false, nlohmann::json::error_handler_t::replace) + "\n");
}

Json JsonFromMatrix(const Eigen::MatrixXd& m) {
  Json rows = Json::array();
  for (int r = 0; r < m.rows(); ++r) {
    Json row = Json::array();
    for (int c = 0; c < m.cols(); ++c) row.push_back(m(r, c));
    rows.push_back(std::move(row));
  }
  return rows;
}

Eigen::MatrixXd MatrixFromJson(const Json& j, int rows, int cols, const std::string& what) {
  auto fail = [&](const std::string& why) {
    throw std::invalid_argument(what + ": " + why + " (expected " + std::to_string(rows) + "x" +
                                std::to_string(cols) + " list of rows)");
  };
  if (!j.is_array() || static_cast<int>(j.size()) != rows) fail("wrong number of rows");
  Eigen::MatrixXd m(rows, cols);
  for (int r = 0; r < rows; ++r) {
    const Json& row = j[r];
    if (!row.is_array() || static_cast<int>(row.size()) != cols) fail("wrong number of columns");
    for (int c = 0; c < cols; ++c) {
      if (!row[c].is_number()) fail("non-numeric entry");
      m(r, c) = row[c].get<double>();
      if (!std::isfinite(m(r, c))) fail("non-finite entry");
    }
  }
  return m;
}

const Json& RequireField(const Json& j, const std::string& key) {
  if (!j.is_object() || !j.contains(key))
    throw std::invalid_argument("missing field '" + key + "'");
  return j.at(key);
}

double NumberField(const Json& j, const std::string& key) {
  const Json& v = RequireField(j, key);
  if (!v.is_number()) throw std::invalid_argument("field '" + key + "' is not a number");
  const double d = v.get<double>();
  if (!std::isfinite(d)) throw std::invalid_argument("field '" + key + "' is not finite");
  return d;
}

Json JsonFromSim3(const Sim3& s) {
  Json j;
  j["scale"] = s.scale;
  j["rotation"] = JsonFromMatrix(s.rotation.toRotationMatrix());
  j["translation"] = {s.translation.x(), s.translation.y(), s.translation.z()};
  return j;
}

Sim3 Sim3FromJson(const Json& j, const std::string& what) {
  try {
    const double s = NumberField(j, "scale");
    if (!(s > 0)) throw std::invalid_argument("scale must be positive");
    const Eigen::Matrix3d r = MatrixFromJson(RequireField(j, "rotation"), 3, 3, "rotation");
    const Eigen::RowVector3d t =
        MatrixFromJson(Json::array({RequireField(j, "translation")}), 1, 3, "translation");
    Eigen::Matrix<double, 3, 4> m;
    m.leftCols<3>() = s * r;
    m.col(3) = t.transpose();
    return Sim3::FromMatrix(m);
  } catch (const std::exception& e) {
    throw std::invalid_argument(what + ": " + e.what());
  }
}

Json JsonFromSim2(const Sim2& s) { return JsonFromMatrix(s.ToMatrix2x3()); }

Sim2 Sim2FromJson(const Json& j, const std::string& what, double tolerance) {
  return Sim2::FromMatrix(MatrixFromJson(j, 2, 3, what), tolerance);
}

}  // namespace geoalign
