#include "georef/export.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <sstream>
#include <stdexcept>

#include "core/error.h"
#include "core/file_util.h"
#include "core/format.h"
#include "core/ply_io.h"
#include "georef/apply.h"

namespace geoalign {

namespace {

// CSV field: quoted when it holds a comma, quote or newline (RFC 4180).
std::string CsvField(const std::string& s) {
  if (s.find_first_of(",\"\n\r") == std::string::npos) return s;
  std::string out = "\"";
  for (char c : s) {
    if (c == '"') out += '"';
    out += c;
  }
  return out + "\"";
}

Json RoundedPosition(double lon, double lat, std::optional<double> alt = std::nullopt) {
  // 1e-9 degrees is 0.1 mm: keeps the files small and exact enough.
  auto r = [](double v, double q) { return std::round(v / q) * q; };
  Json p = Json::array({r(lon, 1e-9), r(lat, 1e-9)});
  if (alt) p.push_back(r(*alt, 1e-4));
  return p;
}

Eigen::Vector2d Apply(const Eigen::Matrix<double, 2, 3>& m, const Eigen::Vector2d& p) {
  return m.leftCols<2>() * p + m.col(2);
}

}  // namespace

double CameraYawDeg(const Rigid3& cam_from_enu) {
  const Eigen::Matrix3d enu_from_cam = cam_from_enu.rotation.conjugate().toRotationMatrix();
  const Eigen::Vector3d up = enu_from_cam * Eigen::Vector3d(0, -1, 0);      // image up (y down)
  const Eigen::Vector3d forward = enu_from_cam * Eigen::Vector3d(0, 0, 1);  // viewing direction
  const Eigen::Vector3d d = up + forward;
  return WrapDegrees360(DegFromRad(std::atan2(d.x(), d.y())));
}

Eigen::Vector3d CorrectCameraSpread(const GeorefUncertainty& u, const Eigen::Vector3d& leveled) {
  Eigen::Vector3d out = leveled;
  out.head<2>() =
      u.camera_spread_center_leveled +
      (leveled.head<2>() - u.camera_spread_center_leveled) / (1.0 + u.camera_spread_correction_rel);
  return out;
}

std::vector<GeolocatedCamera> GeolocateCameras(const std::vector<PosedImage>& images,
                                               const GeorefResult& georef) {
  const LocalEnu enu = georef.Enu();
  std::vector<GeolocatedCamera> out;
  out.reserve(images.size());
  std::vector<Eigen::Vector3d> centers;
  centers.reserve(images.size());
  const Sim3 model_from_leveled = georef.leveled_from_model.Inverse();
  for (const PosedImage& im : images) {
    centers.push_back(
        model_from_leveled *
        CorrectCameraSpread(georef.uncertainty, georef.leveled_from_model * CameraCenter(im)));
  }
  const std::vector<Eigen::Vector3d> crs = ExactCrsFromModel(georef, centers);
  for (size_t i = 0; i < images.size(); ++i) {
    const PosedImage& im = images[i];
    GeolocatedCamera c;
    c.image = im.name;
    c.enu = georef.enu_from_model * centers[i];
    c.crs = crs[i];
    const Eigen::Vector3d llh = enu.Wgs84FromEnu(c.enu);
    c.lat = llh.x();
    c.lon = llh.y();
    c.alt_m = llh.z();
    PosedImage in_enu = im;
    TransformPosedImage(georef.enu_from_model, &in_enu);
    c.yaw_deg = CameraYawDeg(in_enu.cam_from_world);
    c.sigma_m = georef.uncertainty.CameraSigmaM(georef.leveled_from_model * centers[i],
                                                georef.scale_m_per_unit);
    out.push_back(std::move(c));
  }
  return out;
}

void WriteCamerasCsv(const std::string& path, const std::vector<GeolocatedCamera>& cameras) {
  std::string s = "image,lat,lon,alt_m,yaw_deg,sigma_m,source\n";
  for (const GeolocatedCamera& c : cameras) {
    s += CsvField(c.image) + "," + FormatFixed(c.lat, 9) + "," + FormatFixed(c.lon, 9) + "," +
         FormatFixed(c.alt_m, 3) + "," + FormatFixed(c.yaw_deg, 3) + "," +
         FormatFixed(c.sigma_m, 3) + "," + CsvField(c.source) + "\n";
  }
  WriteFileAtomic(path, s);
}

namespace {

// RFC 4180 records: fields split at commas outside quotes, "" inside quotes
// a quote, CRLF or LF line ends.
std::vector<std::vector<std::string>> ParseCsv(const std::string& text) {
  std::vector<std::vector<std::string>> rows;
  std::vector<std::string> row;
  std::string field;
  bool quoted = false;
  for (size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (quoted) {
      if (c != '"') {
        field += c;
      } else if (i + 1 < text.size() && text[i + 1] == '"') {
        field += '"';
        ++i;
      } else {
        quoted = false;
      }
    } else if (c == '"') {
      quoted = true;
    } else if (c == ',') {
      row.push_back(std::move(field));
      field.clear();
    } else if (c == '\n' || c == '\r') {
      if (c == '\r' && i + 1 < text.size() && text[i + 1] == '\n') ++i;
      row.push_back(std::move(field));
      field.clear();
      rows.push_back(std::move(row));
      row.clear();
    } else {
      field += c;
    }
  }
  if (!field.empty() || !row.empty()) {
    row.push_back(std::move(field));
    rows.push_back(std::move(row));
  }
  return rows;
}

bool ParseFiniteDouble(const std::string& s, double* v) {
  if (s.empty()) return false;
  char* end = nullptr;
  *v = std::strtod(s.c_str(), &end);
  return end == s.c_str() + s.size() && std::isfinite(*v);
}

}  // namespace

std::vector<GeolocatedCamera> ReadCamerasCsv(const std::string& path) {
  const std::vector<std::vector<std::string>> rows = ParseCsv(ReadFileToString(path));
  if (rows.empty()) throw BadInput(path, "empty (no header)");
  const std::vector<std::string>& header = rows[0];
  auto column = [&](const std::string& name) -> int {
    for (size_t i = 0; i < header.size(); ++i)
      if (header[i] == name) return static_cast<int>(i);
    return -1;
  };
  const int image = column("image"), lat = column("lat"), lon = column("lon"),
            alt = column("alt_m"), yaw = column("yaw_deg"), sigma = column("sigma_m"),
            source = column("source");
  if (image != 0 || lat < 0 || lon < 0 || alt < 0 || yaw < 0)
    throw BadInput(path, "not a cameras.csv: the header lacks image,lat,lon,alt_m,yaw_deg");
  std::vector<GeolocatedCamera> cameras;
  for (size_t r = 1; r < rows.size(); ++r) {
    const std::vector<std::string>& f = rows[r];
    if (f.size() == 1 && f[0].empty()) continue;  // a blank line
    const std::string where = "row " + std::to_string(r + 1);
    if (f.size() != header.size())
      throw BadInput(path, where + ": " + std::to_string(f.size()) + " fields, the header has " +
                               std::to_string(header.size()));
    auto number = [&](int k) {
      double v = 0;
      if (!ParseFiniteDouble(f[static_cast<size_t>(k)], &v))
        throw BadInput(path, where + ": '" + f[static_cast<size_t>(k)] + "' is not a number (" +
                                 header[static_cast<size_t>(k)] + ")");
      return v;
    };
    GeolocatedCamera c;
    c.image = f[0];
    c.lat = number(lat);
    c.lon = number(lon);
    c.alt_m = number(alt);
    c.yaw_deg = number(yaw);
    if (sigma >= 0) c.sigma_m = number(sigma);
    if (source >= 0) c.source = f[static_cast<size_t>(source)];
    cameras.push_back(std::move(c));
  }
  return cameras;
}

void WriteCamerasGeoJson(const std::string& path, const std::vector<GeolocatedCamera>& cameras) {
  Json features = Json::array();
  for (const GeolocatedCamera& c : cameras) {
    Json f;
    f["type"] = "Feature";
    f["geometry"] = {{"type", "Point"}, {"coordinates", RoundedPosition(c.lon, c.lat, c.alt_m)}};
    f["properties"] = {{"image", c.image},  {"lat", c.lat},         {"lon", c.lon},
                       {"alt_m", c.alt_m},  {"yaw_deg", c.yaw_deg}, {"sigma_m", c.sigma_m},
                       {"source", c.source}};
    features.push_back(std::move(f));
  }
  Json j;
  j["type"] = "FeatureCollection";
  j["features"] = std::move(features);
  WriteJsonFileAtomic(path, j);
}

std::vector<LatLon> RenderFootprint(const NadirView& nadir, const GeorefResult& georef) {
  const double w = nadir.width, h = nadir.height;
  const Eigen::Vector2d corners[4] = {
      {-0.5, -0.5}, {w - 0.5, -0.5}, {w - 0.5, h - 0.5}, {-0.5, h - 0.5}};
  const LocalEnu enu = georef.Enu();
  std::vector<LatLon> ring;
  std::vector<Eigen::Vector2d> en;
  for (const Eigen::Vector2d& px : corners) {
    const Eigen::Vector2d xy = Apply(nadir.ModelFromPixelMatrix(), px);
    const Eigen::Vector3d e = georef.enu_from_leveled * Eigen::Vector3d(xy.x(), xy.y(), 0);
    const Eigen::Vector3d llh = enu.Wgs84FromEnu(e);
    ring.push_back({llh.x(), llh.y()});
    en.push_back(e.head<2>());
  }
  double area2 = 0;  // shoelace in east/north: > 0 is counter-clockwise from above
  for (size_t i = 0; i < en.size(); ++i) {
    const Eigen::Vector2d& a = en[i];
    const Eigen::Vector2d& b = en[(i + 1) % en.size()];
    area2 += a.x() * b.y() - b.x() * a.y();
  }
  if (area2 < 0) std::reverse(ring.begin(), ring.end());
  return ring;
}

void WriteFootprintGeoJson(const std::string& path, const std::vector<LatLon>& ring,
                           const Json& properties) {
  if (ring.size() < 3) throw std::invalid_argument("WriteFootprintGeoJson: fewer than 3 corners");
  Json coords = Json::array();
  for (const LatLon& ll : ring) coords.push_back(RoundedPosition(ll.lon, ll.lat));
  coords.push_back(coords.front());  // closed ring
  Json f;
  f["type"] = "Feature";
  f["geometry"] = {{"type", "Polygon"}, {"coordinates", Json::array({coords})}};
  f["properties"] = properties.is_object() ? properties : Json::object();
  Json j;
  j["type"] = "FeatureCollection";
  j["features"] = Json::array({f});
  WriteJsonFileAtomic(path, j);
}

GeoTransform OrthoGeoTransform(const NadirView& nadir, const GeorefResult& georef) {
  const Sim3 crs_from_leveled = georef.crs_from_model * georef.leveled_from_model.Inverse();
  auto crs_xy = [&](const Eigen::Vector2d& px) {
    const Eigen::Vector2d xy = Apply(nadir.ModelFromPixelMatrix(), px);
    return Eigen::Vector2d((crs_from_leveled * Eigen::Vector3d(xy.x(), xy.y(), 0)).head<2>());
  };
  // Exactly affine in the pixel: the corner, and one step along column and row.
  const Eigen::Vector2d o = crs_xy({-0.5, -0.5});
  const Eigen::Vector2d dc = crs_xy({0.5, -0.5}) - o;
  const Eigen::Vector2d dr = crs_xy({-0.5, 0.5}) - o;
  return {o.x(), dc.x(), dr.x(), o.y(), dc.y(), dr.y()};
}

void WriteOrthoTif(const std::string& path, const ImageU8& render, const NadirView& nadir,
                   const GeorefResult& georef, const GeoTiffWriteOptions& options) {
  if (render.width != nadir.width || render.height != nadir.height) {
    throw std::invalid_argument("WriteOrthoTif: the image is " + std::to_string(render.width) +
                                "x" + std::to_string(render.height) + " but its nadir view " +
                                std::to_string(nadir.width) + "x" + std::to_string(nadir.height));
  }
  WriteGeoTiff(path, render, OrthoGeoTransform(nadir, georef),
               "EPSG:" + std::to_string(georef.epsg), options);
}

void WriteModelGeoPly(const std::string& path, const PointCloud& cloud_in_model,
                      const GeorefResult& georef) {
  // Exact per point (ENU -> WGS84 -> PROJ), z = ellipsoidal height, minus the offset.
  PointCloud cloud = cloud_in_model;
  std::vector<Eigen::Vector3d> model(cloud.size());
  for (size_t i = 0; i < cloud.size(); ++i)
    model[i] = cloud_in_model.origin + cloud_in_model.positions[i];
  const std::vector<Eigen::Vector3d> crs = ExactCrsFromModel(georef, model);
  for (size_t i = 0; i < cloud.size(); ++i) cloud.positions[i] = crs[i] - georef.crs_offset;
  const Eigen::Matrix3f r = georef.crs_from_model.rotation.toRotationMatrix().cast<float>();
  for (Eigen::Vector3f& n : cloud.normals) n = r * n;
  cloud.origin = georef.crs_offset;
  const std::vector<std::string> comments = {
      "geoalign model_geo: EPSG:" + std::to_string(georef.epsg) + " (" + georef.crs_name +
      "), z = metres above the WGS84 ellipsoid; world = offset + position"};
  WritePointsPly(path, cloud, comments);
}

}  // namespace geoalign
