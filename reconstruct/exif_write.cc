#include "reconstruct/exif_write.h"

#include <cmath>
#include <cstdint>
#include <iomanip>
#include <sstream>

#include <exiv2/exiv2.hpp>

#include "core/error.h"

namespace geoalign {

std::string ExifDmsRationals(double abs_deg) {
  abs_deg = std::abs(abs_deg);
  // Work in units of 1e-4 arc seconds so the three parts carry exactly.
  const int64_t total = std::llround(abs_deg * 3600.0 * 10000.0);
  const int64_t deg = total / (3600LL * 10000), rest = total % (3600LL * 10000);
  const int64_t min = rest / (60LL * 10000), sec = rest % (60LL * 10000);
  std::ostringstream s;
  s << deg << "/1 " << min << "/1 " << sec << "/10000";
  return s.str();
}

void WriteExif(const std::string& jpeg_path, const ExifWriteData& data) {
  try {
    auto image = Exiv2::ImageFactory::open(jpeg_path);
    if (!image.get()) throw BadInput(jpeg_path, "exiv2 cannot open the image");
    image->readMetadata();
    Exiv2::ExifData exif;
    exif["Exif.Image.Make"] = data.make;
    exif["Exif.Image.Model"] = data.model;
    exif["Exif.Image.Software"] = std::string("geoalign synth");
    if (!data.datetime_original.empty()) {
      exif["Exif.Image.DateTime"] = data.datetime_original;
      exif["Exif.Photo.DateTimeOriginal"] = data.datetime_original;
    }
    if (data.focal_length_mm > 0) {
      exif["Exif.Photo.FocalLength"] =
          Exiv2::URational(static_cast<uint32_t>(std::lround(data.focal_length_mm * 1000)), 1000);
    }
    if (data.focal_length_35mm > 0) {
      exif["Exif.Photo.FocalLengthIn35mmFilm"] = static_cast<uint16_t>(data.focal_length_35mm);
    }
    if (data.focal_plane_px_per_mm > 0) {
      const Exiv2::URational per_cm(
          static_cast<uint32_t>(std::lround(data.focal_plane_px_per_mm * 10 * 1000)), 1000);
      exif["Exif.Photo.FocalPlaneXResolution"] = per_cm;
      exif["Exif.Photo.FocalPlaneYResolution"] = per_cm;
      exif["Exif.Photo.FocalPlaneResolutionUnit"] = static_cast<uint16_t>(3);  // centimetre
    }
    if (data.width > 0 && data.height > 0) {
      exif["Exif.Photo.PixelXDimension"] = static_cast<uint32_t>(data.width);
      exif["Exif.Photo.PixelYDimension"] = static_cast<uint32_t>(data.height);
    }
    if (data.gps) {
      const ExifGps& g = *data.gps;
      exif["Exif.GPSInfo.GPSVersionID"] = std::string("2 3 0 0");
      exif["Exif.GPSInfo.GPSLatitudeRef"] = std::string(g.lat_deg >= 0 ? "N" : "S");
      exif["Exif.GPSInfo.GPSLatitude"] = ExifDmsRationals(g.lat_deg);
      exif["Exif.GPSInfo.GPSLongitudeRef"] = std::string(g.lon_deg >= 0 ? "E" : "W");
      exif["Exif.GPSInfo.GPSLongitude"] = ExifDmsRationals(g.lon_deg);
      exif["Exif.GPSInfo.GPSAltitudeRef"] = std::string(g.altitude_m >= 0 ? "0" : "1");
      exif["Exif.GPSInfo.GPSAltitude"] = Exiv2::URational(
          static_cast<uint32_t>(std::llround(std::abs(g.altitude_m) * 1000)), 1000);
      exif["Exif.GPSInfo.GPSMapDatum"] = std::string("WGS-84");
    }
    image->setExifData(exif);
    if (data.dji) {
      Exiv2::XmpProperties::registerNs("http://www.dji.com/drone-dji/1.0/", "drone-dji");
      Exiv2::XmpData xmp;
      // As a DJI drone writes them: signed, two decimals ("+45.00", "-89.90").
      auto number = [](double v) {
        const double rounded = std::round(v * 100.0) / 100.0;
        std::ostringstream s;
        s << std::showpos << std::fixed << std::setprecision(2) << (rounded == 0.0 ? 0.0 : rounded);
        return s.str();
      };
      const DjiXmp& d = *data.dji;
      xmp["Xmp.drone-dji.RelativeAltitude"] = number(d.relative_altitude_m);
      xmp["Xmp.drone-dji.GimbalPitchDegree"] = number(d.gimbal_pitch_deg);
      xmp["Xmp.drone-dji.GimbalRollDegree"] = number(d.gimbal_roll_deg);
      xmp["Xmp.drone-dji.GimbalYawDegree"] = number(d.gimbal_yaw_deg);
      xmp["Xmp.drone-dji.FlightYawDegree"] = number(d.flight_yaw_deg);
      image->setXmpData(xmp);
    }
    image->writeMetadata();
  } catch (const Exiv2::AnyError& e) {
    throw BadInput(jpeg_path, std::string("exiv2: ") + e.what());
  }
}

}  // namespace geoalign
