#include "render/image_io.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <string_view>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "core/file_util.h"
#include "core/image_header.h"

namespace geoalign {

void WriteImageAtomic(const std::string& path, const ImageU8& image, int jpeg_quality) {
  if (image.empty() || (image.channels != 1 && image.channels != 3 && image.channels != 4)) {
    throw std::invalid_argument("WriteImageAtomic: need a 1-, 3- or 4-channel image");
  }
  cv::Mat mat(image.height, image.width, CV_8UC(image.channels),
              const_cast<uint8_t*>(image.data.data()));
  cv::Mat out;
  if (image.channels == 3)
    cv::cvtColor(mat, out, cv::COLOR_RGB2BGR);
  else if (image.channels == 4)
    cv::cvtColor(mat, out, cv::COLOR_RGBA2BGRA);
  else
    out = mat;
  // Encoded in memory, then written through core's atomic writer, so a full
  // disk is one error naming the file and its cause (and no codec prints).
  // PNG keeps OpenCV's own setting (zlib's fastest level with the RLE
  // strategy): on a 2048 x 2048 render it encodes in 0.43-0.59 s, against
  // 0.87 s at IMWRITE_PNG_COMPRESSION 1 (which switches to the default
  // strategy), 0.55-0.66 s uncompressed (1.7x the bytes) and 1.2 s at level 3.
  std::vector<uint8_t> bytes;
  bool ok = false;
  try {
    ok = cv::imencode(std::filesystem::path(path).extension().string(), out, bytes,
                      {cv::IMWRITE_JPEG_QUALITY, jpeg_quality});
  } catch (const cv::Exception& e) {
    throw BadInput(path, "cannot encode image: " + e.err);
  }
  if (!ok) throw BadInput(path, "cannot encode image (unknown extension?)");
  WriteFileAtomic(path,
                  std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()));
}

ImageU8 ReadPhotoScaled(const std::string& path, double scale) {
  RequireDecodableSize(path);
  cv::Mat mat;
  try {
    mat = cv::imread(path, cv::IMREAD_COLOR);
  } catch (const cv::Exception& e) {
    throw BadInput(path, "cannot read image: " + e.err);
  }
  if (mat.empty()) throw BadInput(path, "cannot read image");
  if (scale > 0 && scale < 0.999) {
    const int w = std::max(1, static_cast<int>(std::lround(mat.cols * scale)));
    const int h = std::max(1, static_cast<int>(std::lround(mat.rows * scale)));
    cv::resize(mat, mat, cv::Size(w, h), 0, 0, cv::INTER_AREA);
  }
  cv::cvtColor(mat, mat, cv::COLOR_BGR2RGB);
  ImageU8 img(mat.cols, mat.rows, 3);
  for (int y = 0; y < mat.rows; ++y) {
    std::memcpy(img.Pixel(0, y), mat.ptr<uint8_t>(y), static_cast<size_t>(mat.cols) * 3);
  }
  return img;
}

}  // namespace geoalign
