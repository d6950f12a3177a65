#include "reconstruct/exif.h"

#include <cmath>
#include <cstdlib>
#include <mutex>

#include <exiv2/exiv2.hpp>

namespace geoalign {
namespace {

void InitExiv2Once() {
  static std::once_flag once;
  std::call_once(once, [] {
    Exiv2::LogMsg::setLevel(Exiv2::LogMsg::mute);  // library code prints nothing
    Exiv2::XmpParser::initialize();
  });
}

std::optional<double> ExifNumber(const Exiv2::ExifData& exif, const char* key) {
  auto it = exif.findKey(Exiv2::ExifKey(key));
  if (it == exif.end() || it->count() == 0) return std::nullopt;
  const Exiv2::Rational r = it->toRational(0);
  if (r.second == 0) return std::nullopt;
  return static_cast<double>(r.first) / r.second;
}

std::string ExifString(const Exiv2::ExifData& exif, const char* key) {
  auto it = exif.findKey(Exiv2::ExifKey(key));
  if (it == exif.end()) return {};
  std::string s = it->toString();
  while (!s.empty() && (s.back() == ' ' || s.back() == '\0')) s.pop_back();
  return s;
}

// Degrees from the three rationals of GPSLatitude / GPSLongitude.
std::optional<double> ExifDegrees(const Exiv2::ExifData& exif, const char* key) {
  auto it = exif.findKey(Exiv2::ExifKey(key));
  if (it == exif.end() || it->count() < 3) return std::nullopt;
  double deg = 0.0;
  const double div[3] = {1.0, 60.0, 3600.0};
  for (int i = 0; i < 3; ++i) {
    const Exiv2::Rational r = it->toRational(i);
    if (r.second == 0) {
      if (r.first == 0) continue;
      return std::nullopt;
    }
    deg += static_cast<double>(r.first) / r.second / div[i];
  }
  return deg;
}

std::optional<double> XmpNumber(const Exiv2::XmpData& xmp, const std::string& key) {
  for (const auto& datum : xmp) {
    // Match on the property name so that any prefix bound to the DJI namespace works.
    if (datum.tagName() != key) continue;
    const std::string s = datum.toString();
    char* end = nullptr;
    const double v = std::strtod(s.c_str(), &end);
    if (end == s.c_str() || !std::isfinite(v)) return std::nullopt;
    return v;
  }
  return std::nullopt;
}

Json OptionalJson(const std::optional<double>& v) { return v ? Json(*v) : Json(nullptr); }

}  // namespace

std::optional<double> ImageMetadata::FocalLengthPixels() const {
  if (!focal_length_35mm || *focal_length_35mm <= 0 || width <= 0 || height <= 0) {
    return std::nullopt;
  }
  // The 35 mm equivalent is the sensor's: a frame wider than 4:3 is taken as
  // a crop of a 4:3 sensor of the same width (drones' 16:9 modes report the
  // full sensor's equivalent: the Brighton photos, 4000x2250 at 20 mm, have a
  // 2340 px lens; their own diagonal would say 2121 px).
  const double w = std::max(width, height), h = std::min(width, height);
  const double diag_px = std::hypot(w, std::max(h, 0.75 * w));
  return *focal_length_35mm / 43.266615305567875 * diag_px;
}

std::optional<ImageMetadata> ReadImageMetadata(const std::filesystem::path& path,
                                               std::string* error) {
  InitExiv2Once();
  ImageMetadata m;
  m.path = path.string();
  try {
    auto image = Exiv2::ImageFactory::open(path.string());
    if (image.get() == nullptr) {
      *error = "not an image exiv2 can read";
      return std::nullopt;
    }
    image->readMetadata();
    m.width = image->pixelWidth();
    m.height = image->pixelHeight();
    const Exiv2::ExifData& exif = image->exifData();
    if (!exif.empty()) {
      m.make = ExifString(exif, "Exif.Image.Make");
      m.model = ExifString(exif, "Exif.Image.Model");
      m.focal_length_mm = ExifNumber(exif, "Exif.Photo.FocalLength");
      m.focal_length_35mm = ExifNumber(exif, "Exif.Photo.FocalLengthIn35mmFilm");
      if (auto res = ExifNumber(exif, "Exif.Photo.FocalPlaneXResolution"); res && *res > 0) {
        // FocalPlaneResolutionUnit: 2 = inch (the default), 3 = cm, 4 = mm.
        const auto unit = ExifNumber(exif, "Exif.Photo.FocalPlaneResolutionUnit");
        const double mm_per_unit = unit && *unit == 3 ? 10.0 : unit && *unit == 4 ? 1.0 : 25.4;
        m.focal_plane_px_per_mm = *res / mm_per_unit;
      }
      if (m.width <= 0 || m.height <= 0) {
        const auto w = ExifNumber(exif, "Exif.Photo.PixelXDimension");
        const auto h = ExifNumber(exif, "Exif.Photo.PixelYDimension");
        if (w && h) m.width = static_cast<int>(*w), m.height = static_cast<int>(*h);
      }
      const auto lat = ExifDegrees(exif, "Exif.GPSInfo.GPSLatitude");
      const auto lon = ExifDegrees(exif, "Exif.GPSInfo.GPSLongitude");
      if (lat && lon && !(*lat == 0.0 && *lon == 0.0)) {
        GpsFix fix;
        fix.latitude_deg = ExifString(exif, "Exif.GPSInfo.GPSLatitudeRef") == "S" ? -*lat : *lat;
        fix.longitude_deg = ExifString(exif, "Exif.GPSInfo.GPSLongitudeRef") == "W" ? -*lon : *lon;
        if (auto alt = ExifNumber(exif, "Exif.GPSInfo.GPSAltitude")) {
          auto ref = exif.findKey(Exiv2::ExifKey("Exif.GPSInfo.GPSAltitudeRef"));
          const bool below = ref != exif.end() && ref->count() > 0 && ref->toLong(0) == 1;
          fix.altitude_m = below ? -*alt : *alt;
        }
        m.gps = fix;
      }
    }
    const Exiv2::XmpData& xmp = image->xmpData();
    if (!xmp.empty()) {
      m.relative_altitude_m = XmpNumber(xmp, "RelativeAltitude");
      m.absolute_altitude_m = XmpNumber(xmp, "AbsoluteAltitude");
      m.gimbal_yaw_deg = XmpNumber(xmp, "GimbalYawDegree");
      m.gimbal_pitch_deg = XmpNumber(xmp, "GimbalPitchDegree");
      m.gimbal_roll_deg = XmpNumber(xmp, "GimbalRollDegree");
      m.flight_yaw_deg = XmpNumber(xmp, "FlightYawDegree");
      m.flight_pitch_deg = XmpNumber(xmp, "FlightPitchDegree");
      m.flight_roll_deg = XmpNumber(xmp, "FlightRollDegree");
    }
  } catch (const std::exception& e) {
    *error = std::string("unreadable metadata: ") + e.what();
    return std::nullopt;
  }
  return m;
}

Json JsonFromImageMetadata(const ImageMetadata& m) {
  Json j;
  j["width"] = m.width;
  j["height"] = m.height;
  j["make"] = m.make;
  j["model"] = m.model;
  j["focal_length_mm"] = OptionalJson(m.focal_length_mm);
  j["focal_length_35mm"] = OptionalJson(m.focal_length_35mm);
  j["focal_plane_px_per_mm"] = OptionalJson(m.focal_plane_px_per_mm);
  if (m.gps) {
    j["gps"] = {{"lat", m.gps->latitude_deg},
                {"lon", m.gps->longitude_deg},
                {"alt_m", OptionalJson(m.gps->altitude_m)}};
  } else {
    j["gps"] = nullptr;
  }
  j["relative_altitude_m"] = OptionalJson(m.relative_altitude_m);
  j["gimbal_yaw_deg"] = OptionalJson(m.gimbal_yaw_deg);
  j["gimbal_pitch_deg"] = OptionalJson(m.gimbal_pitch_deg);
  j["gimbal_roll_deg"] = OptionalJson(m.gimbal_roll_deg);
  j["flight_yaw_deg"] = OptionalJson(m.flight_yaw_deg);
  return j;
}

}  // namespace geoalign
