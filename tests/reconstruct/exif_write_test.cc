// EXIF written with exiv2 reads back through exiv2, through exiftool (when
// installed) and through the project's reader, with the values asked for.
#include "reconstruct/exif_write.h"

#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include <exiv2/exiv2.hpp>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "core/error.h"
#include "reconstruct/exif.h"

namespace geoalign {
namespace {
namespace fs = std::filesystem;

// A 16 x 12 baseline JPEG without metadata.
const unsigned char kTinyJpeg[] = {
    0xff, 0xd8, 0xff, 0xdb, 0x00, 0x43, 0x00, 0x10, 0x0b, 0x0c, 0x0e, 0x0c, 0x0a, 0x10, 0x0e, 0x0d,
    0x0e, 0x12, 0x11, 0x10, 0x13, 0x18, 0x28, 0x1a, 0x18, 0x16, 0x16, 0x18, 0x31, 0x23, 0x25, 0x1d,
    0x28, 0x3a, 0x33, 0x3d, 0x3c, 0x39, 0x33, 0x38, 0x37, 0x40, 0x48, 0x5c, 0x4e, 0x40, 0x44, 0x57,
    0x45, 0x37, 0x38, 0x50, 0x6d, 0x51, 0x57, 0x5f, 0x62, 0x67, 0x68, 0x67, 0x3e, 0x4d, 0x71, 0x79,
    0x70, 0x64, 0x78, 0x5c, 0x65, 0x67, 0x63, 0xff, 0xdb, 0x00, 0x43, 0x01, 0x11, 0x12, 0x12, 0x18,
    0x15, 0x18, 0x2f, 0x1a, 0x1a, 0x2f, 0x63, 0x42, 0x38, 0x42, 0x63, 0x63, 0x63, 0x63, 0x63, 0x63,
    0x63, 0x63, 0x63, 0x63, 0x63, 0x63, 0x63, 0x63, 0x63, 0x63, 0x63, 0x63, 0x63, 0x63, 0x63, 0x63,
    0x63, 0x63, 0x63, 0x63, 0x63, 0x63, 0x63, 0x63, 0x63, 0x63, 0x63, 0x63, 0x63, 0x63, 0x63, 0x63,
    0x63, 0x63, 0x63, 0x63, 0x63, 0x63, 0x63, 0x63, 0x63, 0x63, 0x63, 0x63, 0xff, 0xc0, 0x00, 0x11,
    0x08, 0x00, 0x0c, 0x00, 0x10, 0x03, 0x01, 0x22, 0x00, 0x02, 0x11, 0x01, 0x03, 0x11, 0x01, 0xff,
    0xc4, 0x00, 0x17, 0x00, 0x00, 0x03, 0x01, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,
    0x00, 0x00, 0x00, 0x00, 0x00, 0x01, 0x02, 0x04, 0xff, 0xc4, 0x00, 0x23, 0x10, 0x00, 0x02, 0x00,
    0x04, 0x05, 0x05, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x01, 0x02, 0x00,
    0x03, 0x11, 0x21, 0x04, 0x31, 0x41, 0x61, 0x81, 0x12, 0x13, 0x22, 0x51, 0xe1, 0xff, 0xc4, 0x00,
    0x15, 0x01, 0x01, 0x01, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,
    0x00, 0x00, 0x02, 0x04, 0xff, 0xc4, 0x00, 0x17, 0x11, 0x00, 0x03, 0x01, 0x00, 0x00, 0x00, 0x00,
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x01, 0x21, 0x12, 0xff, 0xda, 0x00,
    0x0c, 0x03, 0x01, 0x00, 0x02, 0x11, 0x03, 0x11, 0x00, 0x3f, 0x00, 0xc0, 0x11, 0x99, 0x3c, 0xfa,
    0x99, 0xc2, 0x8a, 0x8b, 0x1c, 0xb5, 0x1b, 0x69, 0xc4, 0x4c, 0xe3, 0xdb, 0xc3, 0x2b, 0xd5, 0x18,
    0x94, 0x14, 0x55, 0xc8, 0x5f, 0xd2, 0xdc, 0xfd, 0x1b, 0x43, 0x94, 0x95, 0x44, 0x15, 0x37, 0x51,
    0xc4, 0x13, 0x40, 0x65, 0x20, 0x81, 0x43, 0x12, 0xea, 0x81, 0x3a, 0x7f, 0xff, 0xd9};

fs::path WriteTinyJpeg(const std::string& name) {
  const fs::path dir = fs::path(GEOALIGN_TEST_TMP_DIR) / "exif_write";
  fs::create_directories(dir);
  const fs::path path = dir / name;
  std::ofstream(path, std::ios::binary)
      .write(reinterpret_cast<const char*>(kTinyJpeg), sizeof(kTinyJpeg));
  return path;
}

ExifWriteData SampleData(bool with_gps) {
  ExifWriteData d;
  d.make = "geoalign";
  d.model = "SynthCam";
  d.focal_length_mm = 5.6;
  d.focal_length_35mm = 31;
  d.focal_plane_px_per_mm = 100;
  d.width = 16;
  d.height = 12;
  d.datetime_original = "2026:06:21 10:00:00";
  if (with_gps) d.gps = ExifGps{38.98474531, -107.88630626, 2478.642};
  return d;
}

double DmsToDeg(const Exiv2::Exifdatum& d) {
  return d.toFloat(0) + d.toFloat(1) / 60.0 + d.toFloat(2) / 3600.0;
}

TEST(ExifWrite, DmsRationalsCarryExactly) {
  EXPECT_EQ(ExifDmsRationals(38.5), "38/1 30/1 0/10000");
  EXPECT_EQ(ExifDmsRationals(-107.88630626), "107/1 53/1 107025/10000");
  EXPECT_EQ(ExifDmsRationals(10.99999999999), "11/1 0/1 0/10000");  // no 60 seconds
}

TEST(ExifWrite, ReadsBackThroughExiv2) {
  const fs::path path = WriteTinyJpeg("gps.jpg");
  WriteExif(path.string(), SampleData(true));
  auto image = Exiv2::ImageFactory::open(path.string());
  image->readMetadata();
  const Exiv2::ExifData& exif = image->exifData();
  EXPECT_EQ(exif.findKey(Exiv2::ExifKey("Exif.Image.Make"))->toString(), "geoalign");
  EXPECT_EQ(exif.findKey(Exiv2::ExifKey("Exif.Image.Model"))->toString(), "SynthCam");
  EXPECT_NEAR(exif.findKey(Exiv2::ExifKey("Exif.Photo.FocalLength"))->toFloat(), 5.6, 1e-6);
  EXPECT_EQ(exif.findKey(Exiv2::ExifKey("Exif.Photo.FocalLengthIn35mmFilm"))->toLong(), 31);
  EXPECT_EQ(exif.findKey(Exiv2::ExifKey("Exif.Photo.PixelXDimension"))->toLong(), 16);
  EXPECT_EQ(exif.findKey(Exiv2::ExifKey("Exif.GPSInfo.GPSLatitudeRef"))->toString(), "N");
  EXPECT_EQ(exif.findKey(Exiv2::ExifKey("Exif.GPSInfo.GPSLongitudeRef"))->toString(), "W");
  // 1e-4 arc seconds is 3 mm on the ground.
  EXPECT_NEAR(DmsToDeg(*exif.findKey(Exiv2::ExifKey("Exif.GPSInfo.GPSLatitude"))), 38.98474531,
              1e-7);
  EXPECT_NEAR(DmsToDeg(*exif.findKey(Exiv2::ExifKey("Exif.GPSInfo.GPSLongitude"))), 107.88630626,
              1e-7);
  EXPECT_NEAR(exif.findKey(Exiv2::ExifKey("Exif.GPSInfo.GPSAltitude"))->toFloat(), 2478.642, 1e-3);
  EXPECT_EQ(exif.findKey(Exiv2::ExifKey("Exif.GPSInfo.GPSAltitudeRef"))->toLong(), 0);
}

TEST(ExifWrite, NoGpsWritesNoGpsTags) {
  const fs::path path = WriteTinyJpeg("nogps.jpg");
  WriteExif(path.string(), SampleData(false));
  auto image = Exiv2::ImageFactory::open(path.string());
  image->readMetadata();
  for (const auto& d : image->exifData()) EXPECT_NE(d.groupName(), "GPSInfo") << d.key();
  std::string error;
  const auto meta = ReadImageMetadata(path, &error);
  ASSERT_TRUE(meta) << error;
  EXPECT_FALSE(meta->gps.has_value());
  ASSERT_TRUE(meta->focal_length_mm.has_value());
  EXPECT_NEAR(*meta->focal_length_mm, 5.6, 1e-9);
}

TEST(ExifWrite, ProjectReaderSeesTheGps) {
  const fs::path path = WriteTinyJpeg("reader.jpg");
  WriteExif(path.string(), SampleData(true));
  std::string error;
  const auto meta = ReadImageMetadata(path, &error);
  ASSERT_TRUE(meta) << error;
  EXPECT_EQ(meta->make, "geoalign");
  ASSERT_TRUE(meta->gps.has_value());
  EXPECT_NEAR(meta->gps->latitude_deg, 38.98474531, 1e-7);
  EXPECT_NEAR(meta->gps->longitude_deg, -107.88630626, 1e-7);
  ASSERT_TRUE(meta->gps->altitude_m.has_value());
  EXPECT_NEAR(*meta->gps->altitude_m, 2478.642, 1e-3);
  ASSERT_TRUE(meta->focal_length_35mm.has_value());
  EXPECT_NEAR(*meta->focal_length_35mm, 31, 1e-9);
}

TEST(ExifWrite, ExiftoolReadsFocalAndSignedGps) {
  if (std::system("exiftool -ver > /dev/null 2>&1") != 0)
    GTEST_SKIP() << "exiftool is not installed";
  const fs::path path = WriteTinyJpeg("exiftool.jpg");
  WriteExif(path.string(), SampleData(true));
  const std::string cmd =
      "exiftool -j -n -FocalLength -FocalLengthIn35mmFormat -GPSLatitude -GPSLongitude "
      "-GPSAltitude -Make -ImageWidth '" +
      path.string() + "'";
  FILE* p = popen(cmd.c_str(), "r");
  ASSERT_NE(p, nullptr);
  std::string out;
  std::array<char, 4096> buf;
  size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), p)) > 0) out.append(buf.data(), n);
  ASSERT_EQ(pclose(p), 0) << out;
  const auto j = nlohmann::json::parse(out).at(0);
  EXPECT_NEAR(j.at("FocalLength").get<double>(), 5.6, 1e-9);
  EXPECT_EQ(j.at("FocalLengthIn35mmFormat").get<int>(), 31);
  // exiftool -n applies the refs: west is negative.
  EXPECT_NEAR(j.at("GPSLatitude").get<double>(), 38.98474531, 1e-7);
  EXPECT_NEAR(j.at("GPSLongitude").get<double>(), -107.88630626, 1e-7);
  EXPECT_NEAR(j.at("GPSAltitude").get<double>(), 2478.642, 1e-3);
  EXPECT_EQ(j.at("Make").get<std::string>(), "geoalign");
  EXPECT_EQ(j.at("ImageWidth").get<int>(), 16);
}

TEST(ExifWrite, UnreadableFileIsBadInputNamingIt) {
  const fs::path path = fs::path(GEOALIGN_TEST_TMP_DIR) / "exif_write" / "not_a.jpg";
  fs::create_directories(path.parent_path());
  std::ofstream(path) << "not a jpeg";
  try {
    WriteExif(path.string(), SampleData(true));
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kBadInput);
    EXPECT_NE(std::string(e.what()).find("not_a.jpg"), std::string::npos);
  }
}

}  // namespace
}  // namespace geoalign
