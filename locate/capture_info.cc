#include "locate/capture_info.h"

#include <cstdio>
#include <cstdlib>

#include <exiv2/exiv2.hpp>

namespace geoalign {
namespace {

std::string ExifText(const Exiv2::ExifData& exif, const char* key) {
  auto it = exif.findKey(Exiv2::ExifKey(key));
  if (it == exif.end()) return {};
  std::string s = it->toString();
  while (!s.empty() && (s.back() == ' ' || s.back() == '\0')) s.pop_back();
  return s;
}

std::optional<double> ExifRational(const Exiv2::ExifData& exif, const char* key) {
  auto it = exif.findKey(Exiv2::ExifKey(key));
  if (it == exif.end() || it->count() == 0) return std::nullopt;
  const Exiv2::Rational r = it->toRational(0);
  if (r.second == 0 || r.first <= 0) return std::nullopt;
  return static_cast<double>(r.first) / r.second;
}

// Days since 1970-01-01 of a proleptic Gregorian date (H. Hinnant's algorithm).
long DaysFromCivil(long y, long m, long d) {
  y -= m <= 2;
  const long era = (y >= 0 ? y : y - 399) / 400;
  const long yoe = y - era * 400;
  const long doy = (153 * (m + (m > 2 ? -3 : 9)) + 2) / 5 + d - 1;
  const long doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
  return era * 146097 + doe - 719468;
}

}  // namespace

std::optional<double> SecondsFromExifDateTime(const std::string& datetime) {
  int y = 0, mo = 0, d = 0, h = 0, mi = 0, s = 0;
  if (std::sscanf(datetime.c_str(), "%d:%d:%d %d:%d:%d", &y, &mo, &d, &h, &mi, &s) != 6)
    return std::nullopt;
  if (y < 1900 || mo < 1 || mo > 12 || d < 1 || d > 31 || h < 0 || h > 23 || mi < 0 || mi > 59 ||
      s < 0 || s > 60)
    return std::nullopt;
  return static_cast<double>(DaysFromCivil(y, mo, d)) * 86400.0 + h * 3600.0 + mi * 60.0 + s;
}

CaptureInfo ReadCaptureInfo(const std::filesystem::path& path) {
  CaptureInfo info;
  try {
    Exiv2::LogMsg::setLevel(Exiv2::LogMsg::mute);  // library code prints nothing
    auto image = Exiv2::ImageFactory::open(path.string());
    if (image.get() == nullptr) return info;
    image->readMetadata();
    const Exiv2::ExifData& exif = image->exifData();
    info.datetime_original = ExifText(exif, "Exif.Photo.DateTimeOriginal");
    info.time_s = SecondsFromExifDateTime(info.datetime_original);
    const std::string subsec = ExifText(exif, "Exif.Photo.SubSecTimeOriginal");
    if (info.time_s && !subsec.empty()) {
      char* end = nullptr;
      const double frac = std::strtod(("0." + subsec).c_str(), &end);
      if (frac >= 0 && frac < 1) *info.time_s += frac;
    }
    if (auto res = ExifRational(exif, "Exif.Photo.FocalPlaneXResolution")) {
      // ResolutionUnit: 2 = inch, 3 = cm, 4 = mm (EXIF); default inch.
      const std::string unit = ExifText(exif, "Exif.Photo.FocalPlaneResolutionUnit");
      const double mm_per_unit = unit == "3" ? 10.0 : unit == "4" ? 1.0 : 25.4;
      info.focal_plane_px_per_mm = *res / mm_per_unit;
    }
  } catch (const std::exception&) {
    return CaptureInfo{};
  }
  return info;
}

}  // namespace geoalign
