#include "core/nadir_view.h"

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <stdexcept>

#include "core/error.h"
#include "core/file_util.h"

namespace geoalign {

bool NadirView::IsValid(std::string* error) const {
  if (!std::isfinite(center.x()) || !std::isfinite(center.y())) {
    return *error = "view centre must be finite", false;
  }
  if (!(gsd > 0) || !std::isfinite(gsd)) return *error = "gsd must be > 0", false;
  if (width < 1 || height < 1 || width > kMaxSize || height > kMaxSize) {
    *error = "width and height must be 1.." + std::to_string(kMaxSize) + " pixels (got " +
             std::to_string(width) + "x" + std::to_string(height) + ")";
    return false;
  }
  return true;
}

Eigen::Vector2d NadirView::ModelFromPixel(const Eigen::Vector2d& pixel) const {
  return Eigen::Vector2d(MinX() + (pixel.x() + 0.5) * gsd, MaxY() - (pixel.y() + 0.5) * gsd);
}

Eigen::Vector2d NadirView::PixelFromModel(const Eigen::Vector2d& xy) const {
  return Eigen::Vector2d((xy.x() - MinX()) / gsd - 0.5, (MaxY() - xy.y()) / gsd - 0.5);
}

Eigen::Matrix<double, 2, 3> NadirView::ModelFromPixelMatrix() const {
  Eigen::Matrix<double, 2, 3> m;
  m << gsd, 0, MinX() + 0.5 * gsd, 0, -gsd, MaxY() - 0.5 * gsd;
  return m;
}

Json JsonFromNadirView(const NadirView& view, const std::string& frame, const std::string& source) {
  Json j;
  j["center"] = {view.center.x(), view.center.y()};
  j["gsd"] = view.gsd;
  j["width"] = view.width;
  j["height"] = view.height;
  j["model_from_pixel"] = JsonFromMatrix(view.ModelFromPixelMatrix());
  j["frame"] = frame;
  j["source"] = source;
  return j;
}

namespace {

NadirView SamplingFromJson(const Json& json) {
  NadirView v;
  const Json& c = RequireField(json, "center");
  if (!c.is_array() || c.size() != 2 || !c[0].is_number() || !c[1].is_number()) {
    throw std::invalid_argument("'center' must be [X, Y]");
  }
  v.center = Eigen::Vector2d(c[0].get<double>(), c[1].get<double>());
  const Json& g = RequireField(json, "gsd");
  const Json& w = RequireField(json, "width");
  const Json& h = RequireField(json, "height");
  if (!g.is_number() || !w.is_number_integer() || !h.is_number_integer()) {
    throw std::invalid_argument("'gsd' must be a number, 'width'/'height' integers");
  }
  v.gsd = g.get<double>();
  v.width = w.get<int>();
  v.height = h.get<int>();
  return v;
}

// model_from_pixel as written must be the sampling of center/gsd/width/height
// (to a millionth of a pixel): georef maps pixels through it.
void CheckModelFromPixel(const Json& json, const NadirView& v) {
  const Eigen::MatrixXd m =
      MatrixFromJson(RequireField(json, "model_from_pixel"), 2, 3, "model_from_pixel");
  const double off = (m - v.ModelFromPixelMatrix()).cwiseAbs().maxCoeff();
  if (!(off <= 1e-6 * v.gsd)) {
    throw std::invalid_argument(
        "model_from_pixel is not the sampling of center, gsd, width and height "
        "(contract.md)");
  }
}

std::string StringOr(const Json& json, const char* key, const std::string& fallback) {
  return json.contains(key) && json[key].is_string() ? json[key].get<std::string>() : fallback;
}

}  // namespace

NadirView NadirViewFromJson(const Json& json, const std::string& what, std::string* frame,
                            std::string* source) {
  NadirView v;
  try {
    v = SamplingFromJson(json);
  } catch (const std::exception& e) {
    throw BadInput(what, e.what());
  }
  std::string error;
  if (!v.IsValid(&error)) throw BadInput(what, error);
  try {
    CheckModelFromPixel(json, v);
  } catch (const std::exception& e) {
    throw BadInput(what, e.what());
  }
  if (frame) *frame = StringOr(json, "frame", "model");
  if (source) *source = StringOr(json, "source", "");
  return v;
}

void WriteNadirViewJson(const std::string& path, const NadirView& view, const std::string& frame,
                        const std::string& source) {
  WriteJsonFileAtomic(path, JsonFromNadirView(view, frame, source));
}

NadirView ReadNadirViewJson(const std::string& path, std::string* frame, std::string* source) {
  return NadirViewFromJson(ReadJsonFile(path), path, frame, source);
}

Json NadirImageJson(const std::string& png_path) {
  const std::string bytes = ReadFileToString(png_path);
  uint64_t h = 1469598103934665603ull;  // FNV-1a, 64 bit
  for (unsigned char c : bytes) {
    h ^= c;
    h *= 1099511628211ull;
  }
  char hex[17];
  std::snprintf(hex, sizeof(hex), "%016llx", static_cast<unsigned long long>(h));
  return {{"bytes", bytes.size()}, {"fnv1a64", hex}};
}

bool NadirImageMatches(const Json& nadir_json, const std::string& png_path, std::string* why) {
  if (!nadir_json.is_object() || !nadir_json.contains("image")) return true;
  const Json& recorded = nadir_json["image"];
  std::error_code ec;
  if (!std::filesystem::is_regular_file(png_path, ec)) {
    *why = "missing";
    return false;
  }
  const Json actual = NadirImageJson(png_path);
  const Json bytes = recorded.is_object() ? recorded.value("bytes", Json()) : Json();
  const Json hash = recorded.is_object() ? recorded.value("fnv1a64", Json()) : Json();
  if (bytes == actual["bytes"] && hash == actual["fnv1a64"]) return true;
  *why = "its " + actual["bytes"].dump() + " bytes (FNV-1a " +
         actual["fnv1a64"].get<std::string>() + ") are not the " + bytes.dump() + " bytes (" +
         hash.dump() + ") the JSON describes";
  return false;
}

void CheckNadirImageMatches(const std::string& json_path, const std::string& png_path) {
  std::string why;
  if (!NadirImageMatches(ReadJsonFile(json_path), png_path, &why)) {
    throw BadInput(png_path, "not the image " + json_path + " describes (" + why +
                                 "): a render interrupted between its two files; render again");
  }
}

}  // namespace geoalign
