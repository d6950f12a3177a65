#pragma once
// What locate needs from a photo's EXIF beyond reconstruct/exif.h: the capture
// time (DateTimeOriginal + SubSecTimeOriginal) for the sequence order and its
// motion model, and the focal plane resolution (which with the focal length in
// millimetres gives the focal length in pixels exactly). Read through exiv2.

#include <filesystem>
#include <optional>
#include <string>

namespace geoalign {

struct CaptureInfo {
  std::string datetime_original;                // "YYYY:MM:DD HH:MM:SS" as written ("" when none)
  std::optional<double> time_s;                 // seconds since 1970-01-01 (the clock's own zone)
  std::optional<double> focal_plane_px_per_mm;  // FocalPlaneXResolution per mm
};

// Never throws: a file exiv2 cannot read gives an empty CaptureInfo.
CaptureInfo ReadCaptureInfo(const std::filesystem::path& path);

// "YYYY:MM:DD HH:MM:SS" (EXIF) to seconds since 1970-01-01; nullopt when malformed.
std::optional<double> SecondsFromExifDateTime(const std::string& datetime);

}  // namespace geoalign
