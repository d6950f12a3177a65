#pragma once
// EXIF and DJI XMP metadata of a photo, read through exiv2. Every field is
// optional: photos without EXIF (renders, scans, stripped files) are fine.

#include <filesystem>
#include <optional>
#include <string>

#include "core/json_io.h"

namespace geoalign {

struct GpsFix {
  double latitude_deg = 0.0;         // WGS84, north positive
  double longitude_deg = 0.0;        // WGS84, east positive
  std::optional<double> altitude_m;  // EXIF GPSAltitude (nominally above sea level)
};

struct ImageMetadata {
  std::string path;
  int width = 0;  // pixels, from the image itself (0 when unknown)
  int height = 0;
  std::string make, model;
  std::optional<double> focal_length_mm;
  std::optional<double> focal_length_35mm;  // EXIF FocalLengthIn35mmFilm
  // EXIF FocalPlaneXResolution in pixels per millimetre (the sensor's pitch).
  std::optional<double> focal_plane_px_per_mm;
  std::optional<GpsFix> gps;
  // DJI XMP (drone-dji namespace).
  std::optional<double> relative_altitude_m;  // above the take-off point
  std::optional<double> absolute_altitude_m;
  std::optional<double> gimbal_yaw_deg, gimbal_pitch_deg, gimbal_roll_deg;
  std::optional<double> flight_yaw_deg, flight_pitch_deg, flight_roll_deg;

  // The focal length in pixels that the metadata implies for an image of
  // `width` x `height` pixels, from the 35 mm equivalent (diagonal of 43.27 mm;
  // a frame wider than 4:3 counts as a crop of a 4:3 sensor of its width).
  std::optional<double> FocalLengthPixels() const;
};

// Reads what the file has. Returns nullopt (with `error` set) when exiv2 cannot
// open the file as an image at all; a photo without metadata gives an
// ImageMetadata with only the size. Never throws for a bad file.
std::optional<ImageMetadata> ReadImageMetadata(const std::filesystem::path& path,
                                               std::string* error);

Json JsonFromImageMetadata(const ImageMetadata& metadata);

}  // namespace geoalign
