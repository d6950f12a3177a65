#pragma once
// Writing EXIF into JPEG files through exiv2 (for synthetic surveys and
// tests). The reader is reconstruct/exif.h.

#include <optional>
#include <string>

namespace geoalign {

struct ExifGps {
  double lat_deg = 0;     // WGS84, north positive
  double lon_deg = 0;     // east positive
  double altitude_m = 0;  // written as GPSAltitude with GPSAltitudeRef 0/1 (above/below)
};

// DJI's XMP (namespace http://www.dji.com/drone-dji/1.0/), as DJI drones
// write it (signed, two decimals): barometric height above the take-off point
// and the gimbal's angles in DJI's convention (core/gimbal.h; pitch -90 =
// straight down).
struct DjiXmp {
  double relative_altitude_m = 0;
  double gimbal_pitch_deg = -90, gimbal_roll_deg = 0, gimbal_yaw_deg = 0;
  double flight_yaw_deg = 0;
};

struct ExifWriteData {
  std::string make = "geoalign";
  std::string model = "synth";
  double focal_length_mm = 0;        // Exif.Photo.FocalLength (0 = not written)
  int focal_length_35mm = 0;         // Exif.Photo.FocalLengthIn35mmFilm (0 = not written)
  double focal_plane_px_per_mm = 0;  // FocalPlaneX/YResolution in pixels per cm (0 = not written)
  int width = 0;                     // Exif.Photo.PixelXDimension / PixelYDimension
  int height = 0;
  std::string datetime_original;  // "YYYY:MM:DD HH:MM:SS" (empty = not written)
  std::optional<ExifGps> gps;     // none: no GPS tags at all
  std::optional<DjiXmp> dji;      // none: no XMP
};

// Replaces the EXIF block of an existing JPEG at `jpeg_path` in place (call
// it on an AtomicOutput temp path before Commit()). Throws Error(kBadInput)
// naming the file when exiv2 cannot open or write it.
void WriteExif(const std::string& jpeg_path, const ExifWriteData& data);

// "D/1 M/1 S*10000/10000" as EXIF GPS rationals for |deg|, rounded to 1e-4 s.
std::string ExifDmsRationals(double abs_deg);

}  // namespace geoalign
