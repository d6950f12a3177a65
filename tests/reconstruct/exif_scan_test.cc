// EXIF/XMP reading on real DJI photos, and the photo-folder scan (which files
// COLMAP gets to see).
#include <cmath>

#include <gtest/gtest.h>

#include "core/gimbal.h"
#include "core/transforms.h"
#include "reconstruct/exif.h"
#include "reconstruct/image_scan.h"
#include "test_support.h"

namespace geoalign {
namespace {
namespace fs = std::filesystem;
using testing::FakeJpeg;
using testing::WriteBytes;

TEST(Exif, ReadsDjiExifAndXmp) {
  if (!testing::HaveBrighton()) GTEST_SKIP() << "needs ../shared/data/brighton_beach/images";
  std::string error;
  const auto m = ReadImageMetadata(testing::BrightonImages() / "DJI_0018.JPG", &error);
  ASSERT_TRUE(m) << error;
  EXPECT_EQ(m->width, 4000);
  EXPECT_EQ(m->height, 2250);
  EXPECT_EQ(m->make, "DJI");
  EXPECT_EQ(m->model, "FC300S");
  ASSERT_TRUE(m->focal_length_mm);
  EXPECT_NEAR(*m->focal_length_mm, 3.61, 0.01);
  ASSERT_TRUE(m->focal_length_35mm);
  EXPECT_NEAR(*m->focal_length_35mm, 20, 0.5);
  ASSERT_TRUE(m->gps);
  EXPECT_NEAR(m->gps->latitude_deg, 46.842, 0.002);    // README: 46.842 N
  EXPECT_NEAR(m->gps->longitude_deg, -91.994, 0.002);  // 91.994 W: negative
  ASSERT_TRUE(m->gps->altitude_m);
  ASSERT_TRUE(m->relative_altitude_m);
  EXPECT_NEAR(*m->relative_altitude_m, 40.0, 10.0);  // about 40 m above ground
  ASSERT_TRUE(m->gimbal_pitch_deg);
  EXPECT_NEAR(*m->gimbal_pitch_deg, -90.0, 1.0);  // near-nadir
  EXPECT_TRUE(m->gimbal_yaw_deg && m->gimbal_roll_deg && m->flight_yaw_deg);
  // 20 mm equivalent on a 16:9 crop of a 4:3 sensor 4000 px wide: 2311 px;
  // the lens is 3.61 mm on a 6.17 mm wide sensor, 2340 px (the crop's own
  // diagonal would say 2121 px).
  ASSERT_TRUE(m->FocalLengthPixels());
  EXPECT_NEAR(*m->FocalLengthPixels(), 20.0 / 43.2666 * 5000.0, 1.0);
  EXPECT_LT(std::abs(*m->FocalLengthPixels() - 3.61 / 6.17 * 4000.0), 0.015 * 2340.0);
  const Json j = JsonFromImageMetadata(*m);
  EXPECT_TRUE(j["gps"].is_object());
  EXPECT_TRUE(j["relative_altitude_m"].is_number());
}

// The first strip of the Brighton flight (DJI_0018-0023, untouched since the
// drone wrote them; the next strip was turned 180 degrees by a photo viewer
// later): core/gimbal.h makes each a camera looking straight down (0.1
// degree off) with its image top along the flight, which flies north-east
// with the gimbal's yaw. (On the photos themselves the ground moves down the
// frame from one to the next: the camera moves towards the image top.)
TEST(Exif, BrightonGimbalAnglesLookDownWithTheImageTopAlongTheFlight) {
  if (!testing::HaveBrighton()) GTEST_SKIP() << "needs ../shared/data/brighton_beach/images";
  std::string error;
  const auto first = ReadImageMetadata(testing::BrightonImages() / "DJI_0018.JPG", &error);
  const auto last = ReadImageMetadata(testing::BrightonImages() / "DJI_0023.JPG", &error);
  ASSERT_TRUE(first && last) << error;
  ASSERT_TRUE(first->gps && last->gps);
  const double north_m = (last->gps->latitude_deg - first->gps->latitude_deg) * 111200.0;
  const double east_m = (last->gps->longitude_deg - first->gps->longitude_deg) * 111200.0 *
                        std::cos(RadFromDeg(first->gps->latitude_deg));
  const double track_deg = DegFromRad(std::atan2(east_m, north_m));
  EXPECT_GT(std::hypot(east_m, north_m), 40.0);
  for (const auto& m : {first, last}) {
    ASSERT_TRUE(m->gimbal_yaw_deg && m->gimbal_pitch_deg && m->gimbal_roll_deg);
    const Eigen::Matrix3d enu_from_camera =
        EnuFromCamera({*m->gimbal_yaw_deg, *m->gimbal_pitch_deg, *m->gimbal_roll_deg});
    EXPECT_GT(-enu_from_camera(2, 2), std::cos(RadFromDeg(0.2)));  // looking down
    const Eigen::Vector3d top = -enu_from_camera.col(1);
    const double top_deg = DegFromRad(std::atan2(top.x(), top.y()));
    EXPECT_LT(std::abs(std::remainder(top_deg - track_deg, 360.0)), 10.0)
        << "image top " << top_deg << ", track " << track_deg;
  }
}

TEST(Exif, PhotosWithoutMetadataAreFine) {
  const fs::path dir = testing::FreshTmp("exif_none");
  WriteBytes(dir / "plain.jpg", FakeJpeg(64, 48));
  std::string error;
  const auto m = ReadImageMetadata(dir / "plain.jpg", &error);
  ASSERT_TRUE(m) << error;
  EXPECT_FALSE(m->gps);
  EXPECT_FALSE(m->focal_length_mm);
  EXPECT_FALSE(m->relative_altitude_m);
  EXPECT_FALSE(m->FocalLengthPixels());
  WriteBytes(dir / "garbage.jpg", "hello");
  EXPECT_FALSE(ReadImageMetadata(dir / "garbage.jpg", &error));
  EXPECT_FALSE(error.empty());
}

TEST(ImageScan, ChecksJpegAndPngStructure) {
  const fs::path dir = testing::FreshTmp("scan_check");
  int w = 0, h = 0;
  std::string reason;
  WriteBytes(dir / "ok.jpg", FakeJpeg(640, 480));
  EXPECT_TRUE(CheckImageFile(dir / "ok.jpg", &w, &h, &reason)) << reason;
  EXPECT_EQ(w, 640);
  EXPECT_EQ(h, 480);
  WriteBytes(dir / "cut.jpg", FakeJpeg(640, 480, /*with_eoi=*/false));
  EXPECT_FALSE(CheckImageFile(dir / "cut.jpg", &w, &h, &reason));
  EXPECT_NE(reason.find("truncated"), std::string::npos) << reason;
  WriteBytes(dir / "header.jpg", FakeJpeg(640, 480).substr(0, 9));
  EXPECT_FALSE(CheckImageFile(dir / "header.jpg", &w, &h, &reason));
  WriteBytes(dir / "text.jpg", "this is not a jpeg");
  EXPECT_FALSE(CheckImageFile(dir / "text.jpg", &w, &h, &reason));
  EXPECT_NE(reason.find("not a JPEG"), std::string::npos) << reason;
  WriteBytes(dir / "empty.jpg", "");
  EXPECT_FALSE(CheckImageFile(dir / "empty.jpg", &w, &h, &reason));
  EXPECT_EQ(reason, "empty file");
  // A PNG: signature, IHDR 3x2, IEND.
  std::string png = "\x89PNG\r\n\x1a\n";
  png += std::string("\0\0\0\x0dIHDR\0\0\0\x03\0\0\0\x02\x08\x02\0\0\0", 21) + "CRC!";
  png += std::string("\0\0\0\0IEND\xae\x42\x60\x82", 12);
  WriteBytes(dir / "ok.png", png);
  EXPECT_TRUE(CheckImageFile(dir / "ok.png", &w, &h, &reason)) << reason;
  EXPECT_EQ(w, 3);
  EXPECT_EQ(h, 2);
  WriteBytes(dir / "cut.png", png.substr(0, 40));
  EXPECT_FALSE(CheckImageFile(dir / "cut.png", &w, &h, &reason));
  if (testing::HaveBrighton()) {
    const fs::path real = testing::BrightonImages() / "DJI_0018.JPG";
    EXPECT_TRUE(CheckImageFile(real, &w, &h, &reason)) << reason;
    EXPECT_EQ(w, 4000);
    EXPECT_EQ(h, 2250);
    const std::string bytes = ReadFileToString(real);
    WriteBytes(dir / "real_cut.jpg", bytes.substr(0, bytes.size() / 2));
    EXPECT_FALSE(CheckImageFile(dir / "real_cut.jpg", &w, &h, &reason));
    EXPECT_NE(reason.find("truncated"), std::string::npos) << reason;
  }
}

TEST(ImageScan, SkipsNonImagesAndCorruptFilesWithReasons) {
  const fs::path dir = testing::FreshTmp("scan folder with spaces");
  WriteBytes(dir / "b photo.JPG", FakeJpeg(100, 80));
  WriteBytes(dir / "a.jpeg", FakeJpeg(100, 80));
  WriteBytes(dir / "c.jpg", FakeJpeg(100, 80, false));
  WriteBytes(dir / "readme.md", "# notes");
  WriteBytes(dir / ".hidden.jpg", FakeJpeg(100, 80));
  fs::create_directories(dir / "sub.jpg");
  const ImageScanReport r = ScanImageFolder(dir);
  ASSERT_EQ(r.images.size(), 2u);
  EXPECT_EQ(r.images[0].name, "a.jpeg");
  EXPECT_EQ(r.images[1].name, "b photo.JPG");
  EXPECT_EQ(r.images[1].path, (dir / "b photo.JPG").string());
  EXPECT_EQ(r.images[1].width, 100);
  ASSERT_EQ(r.skipped.size(), 2u);
  EXPECT_EQ(r.skipped[0].name, "c.jpg");
  EXPECT_NE(r.skipped[0].reason.find("truncated"), std::string::npos);
  EXPECT_EQ(r.skipped[1].name, "readme.md");
  EXPECT_THROW(ScanImageFolder(dir / "missing"), Error);
}

}  // namespace
}  // namespace geoalign
