// render/image_io against OpenCV's own codecs: the PNG and JPEG it writes
// read back by OpenCV (PNG exactly), and the photos it reads (PNG of every
// colour type, JPEG, TIFF; downscaled) equal to what OpenCV's imread gives;
// bad files are BadInput naming the file.
#include "render/image_io.h"

#include <filesystem>
#include <fstream>
#include <random>
#include <string>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "tests/expect_bad_input.h"

namespace geoalign {
namespace {

namespace fs = std::filesystem;

fs::path Dir() {
  const fs::path d = fs::path(GEOALIGN_TEST_TMP_DIR) / "image_io";
  fs::create_directories(d);
  return d;
}

// A smooth gradient with noise (compressible, and not trivially so).
ImageU8 Pattern(int w, int h, int channels) {
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> noise(0, 20);
  ImageU8 img(w, h, channels);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      for (int c = 0; c < channels; ++c) {
        img.Pixel(x, y)[c] = static_cast<uint8_t>((x * (c + 1) + y * 2 + noise(rng)) % 256);
      }
    }
  }
  return img;
}

cv::Mat RgbOf(const ImageU8& img) {
  return cv::Mat(img.height, img.width, CV_8UC(img.channels), const_cast<uint8_t*>(img.data.data()))
      .clone();
}

// imread as the reader's reference: 3-channel RGB.
cv::Mat OpenCvRgb(const fs::path& p) {
  cv::Mat m = cv::imread(p.string(), cv::IMREAD_COLOR | cv::IMREAD_IGNORE_ORIENTATION);
  cv::cvtColor(m, m, cv::COLOR_BGR2RGB);
  return m;
}

double MaxDiff(const cv::Mat& a, const cv::Mat& b) {
  if (a.size() != b.size() || a.type() != b.type()) return 1e9;
  cv::Mat d;
  cv::absdiff(a, b, d);
  double m = 0;
  cv::minMaxLoc(d.reshape(1), nullptr, &m);
  return m;
}

TEST(ImageIo, PngIsWrittenLosslesslyInEveryChannelCount) {
  for (int channels : {1, 3, 4}) {
    const ImageU8 img = Pattern(123, 77, channels);
    const fs::path p = Dir() / ("w" + std::to_string(channels) + ".png");
    WriteImageAtomic(p.string(), img);
    cv::Mat back = cv::imread(p.string(), cv::IMREAD_UNCHANGED);
    ASSERT_EQ(back.channels(), channels);
    if (channels == 3) cv::cvtColor(back, back, cv::COLOR_BGR2RGB);
    if (channels == 4) cv::cvtColor(back, back, cv::COLOR_BGRA2RGBA);
    EXPECT_EQ(MaxDiff(back, RgbOf(img)), 0) << channels << " channels";
  }
}

TEST(ImageIo, JpegIsWrittenAtItsQualityWithoutAlpha) {
  const ImageU8 img = Pattern(160, 120, 4);
  const fs::path hi = Dir() / "q95.jpg", lo = Dir() / "q20.JPEG";
  WriteImageAtomic(hi.string(), img, 95);
  WriteImageAtomic(lo.string(), img, 20);
  const cv::Mat back = OpenCvRgb(hi);
  cv::Mat rgb, bgr;
  cv::cvtColor(RgbOf(img), rgb, cv::COLOR_RGBA2RGB);
  // As good as OpenCV's own encoder at that quality (the pattern's noise and
  // wrapped ramps are hard on JPEG).
  cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  const fs::path ref = Dir() / "q95_opencv.jpg";
  ASSERT_TRUE(cv::imwrite(ref.string(), bgr, {cv::IMWRITE_JPEG_QUALITY, 95}));
  EXPECT_GT(cv::PSNR(back, rgb), cv::PSNR(OpenCvRgb(ref), rgb) - 0.5);
  EXPECT_LT(fs::file_size(lo), fs::file_size(hi));
}

TEST(ImageIo, PhotosReadAsOpenCvReadsThem) {
  const ImageU8 rgb = Pattern(97, 64, 3);
  cv::Mat bgr;
  cv::cvtColor(RgbOf(rgb), bgr, cv::COLOR_RGB2BGR);
  cv::Mat grey, bgra, wide;
  cv::cvtColor(bgr, grey, cv::COLOR_BGR2GRAY);
  cv::cvtColor(bgr, bgra, cv::COLOR_BGR2BGRA);
  bgr.convertTo(wide, CV_16UC3, 257.0);
  const std::vector<std::pair<std::string, cv::Mat>> files = {
      {"rgb.png", bgr},    {"grey.png", grey}, {"rgba.png", bgra},
      {"rgb16.png", wide}, {"rgb.jpg", bgr},   {"grey.jpg", grey},
      {"rgb.tif", bgr},    {"grey.tif", grey}, {"rgba.tif", bgra},
  };
  for (const auto& [name, mat] : files) {
    const fs::path p = Dir() / ("r_" + name);
    ASSERT_TRUE(cv::imwrite(p.string(), mat)) << name;
    const cv::Mat ref = OpenCvRgb(p);
    EXPECT_LE(MaxDiff(RgbOf(ReadPhotoScaled(p.string(), 1.0)), ref), 1.0) << name;
    cv::Mat small;
    cv::resize(ref, small, cv::Size(49, 32), 0, 0, cv::INTER_AREA);
    EXPECT_LE(MaxDiff(RgbOf(ReadPhotoScaled(p.string(), 0.5)), small), 1.0) << name;
  }
}

TEST(ImageIo, BadFilesAreBadInputNamingTheFile) {
  const fs::path good = Dir() / "good.png";
  WriteImageAtomic(good.string(), Pattern(64, 64, 3));
  std::string bytes;
  {
    std::ifstream in(good, std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(in), {});
  }
  const fs::path cut = Dir() / "cut.png", text = Dir() / "text.jpg", missing = Dir() / "none.png";
  std::ofstream(cut, std::ios::binary) << bytes.substr(0, bytes.size() / 2);
  std::ofstream(text) << "not an image\n";
  testing::ExpectBadInput([&] { ReadPhotoScaled(cut.string(), 1.0); }, cut.string(), "PNG");
  testing::ExpectBadInput([&] { ReadPhotoScaled(text.string(), 1.0); }, text.string(),
                          "not a PNG, JPEG or TIFF");
  testing::ExpectBadInput([&] { ReadPhotoScaled(missing.string(), 1.0); }, missing.string(),
                          "no such file");
  const fs::path webp = Dir() / "out.webp";
  testing::ExpectBadInput([&] { WriteImageAtomic(webp.string(), Pattern(8, 8, 3)); }, webp.string(),
                          ".png, .jpg or .jpeg");
  EXPECT_FALSE(fs::exists(webp));
}

}  // namespace
}  // namespace geoalign
