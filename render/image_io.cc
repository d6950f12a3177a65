#include "render/image_io.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <csetjmp>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <optional>
#include <string_view>
#include <vector>

// jpeglib.h needs FILE and size_t (cstdio, above) first.
#include <jpeglib.h>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <png.h>
#include <tiffio.h>
#include <zlib.h>

#include "core/error.h"
#include "core/file_util.h"
#include "core/image_header.h"

// The codecs are libpng, libjpeg(-turbo) and libtiff themselves, not OpenCV's
// imgcodecs: Debian's imgcodecs links GDAL, GDCM, Poppler and some 140
// libraries in all, whose loading alone took ~0.1 s of every `geoalign
// render` process (the renderer needs only these three).

namespace geoalign {

namespace {

constexpr size_t kMessageSize = 256;

std::string LowerExtension(const std::string& path) {
  std::string e = std::filesystem::path(path).extension().string();
  std::transform(e.begin(), e.end(), e.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return e;
}

// ---- PNG (libpng's errors longjmp back to the setjmp of the caller; no C++
// object is created between the two, so none is skipped).

struct PngContext {
  std::vector<uint8_t>* out = nullptr;
  char message[kMessageSize] = "";
};

void PngError(png_structp png, png_const_charp message) {
  auto* c = static_cast<PngContext*>(png_get_error_ptr(png));
  std::snprintf(c->message, sizeof(c->message), "%s", message);
  png_longjmp(png, 1);
}

void PngWarning(png_structp, png_const_charp) {}  // no output from library code

void PngWrite(png_structp png, png_bytep data, png_size_t n) {
  auto* c = static_cast<PngContext*>(png_get_io_ptr(png));
  c->out->insert(c->out->end(), data, data + n);
}

void PngFlush(png_structp) {}

// zlib's fastest level with the RLE strategy and the Sub filter: OpenCV's
// encoder's default, byte for byte. Measured through OpenCV on a 2048 x 2048
// render: 0.43-0.59 s, against 0.87 s at level 1 with the default strategy,
// 0.55-0.66 s uncompressed (1.7x the bytes) and 1.2 s at level 3.
bool EncodePng(const ImageU8& image, PngContext* c) {
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, c, PngError, PngWarning);
  if (png == nullptr) return false;
  png_infop info = png_create_info_struct(png);
  if (info == nullptr || setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, &info);
    return false;
  }
  png_set_write_fn(png, c, PngWrite, PngFlush);
  const int type = image.channels == 1   ? PNG_COLOR_TYPE_GRAY
                   : image.channels == 3 ? PNG_COLOR_TYPE_RGB
                                         : PNG_COLOR_TYPE_RGB_ALPHA;
  png_set_IHDR(png, info, static_cast<png_uint_32>(image.width),
               static_cast<png_uint_32>(image.height), 8, type, PNG_INTERLACE_NONE,
               PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_set_filter(png, PNG_FILTER_TYPE_BASE, PNG_FILTER_SUB);
  png_set_compression_level(png, Z_BEST_SPEED);
  png_set_compression_strategy(png, Z_RLE);
  png_write_info(png, info);
  for (int y = 0; y < image.height; ++y)
    png_write_row(png, const_cast<png_bytep>(image.Pixel(0, y)));
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  return true;
}

// Decodes into *pixels (RGB, 8 bits): palettes expanded, 16 bits stripped,
// grey made RGB, alpha dropped.
bool DecodePng(std::FILE* file, PngContext* c, std::vector<uint8_t>* pixels,
               std::vector<png_bytep>* rows, int* w, int* h) {
  png_structp png = png_create_read_struct(PNG_LIBPNG_VER_STRING, c, PngError, PngWarning);
  if (png == nullptr) return false;
  png_infop info = png_create_info_struct(png);
  if (info == nullptr || setjmp(png_jmpbuf(png))) {
    png_destroy_read_struct(&png, &info, nullptr);
    return false;
  }
  png_init_io(png, file);
  png_set_user_limits(png, 1u << 20, 1u << 20);
  png_read_info(png, info);
  png_set_expand(png);
  png_set_strip_16(png);
  png_set_strip_alpha(png);
  png_set_gray_to_rgb(png);
  png_set_interlace_handling(png);
  png_read_update_info(png, info);
  *w = static_cast<int>(png_get_image_width(png, info));
  *h = static_cast<int>(png_get_image_height(png, info));
  if (png_get_rowbytes(png, info) != static_cast<size_t>(*w) * 3) png_error(png, "not RGB");
  pixels->resize(static_cast<size_t>(*w) * *h * 3);
  rows->resize(static_cast<size_t>(*h));
  for (int y = 0; y < *h; ++y) (*rows)[y] = pixels->data() + static_cast<size_t>(y) * *w * 3;
  png_read_image(png, rows->data());
  png_read_end(png, nullptr);
  png_destroy_read_struct(&png, &info, nullptr);
  return true;
}

// ---- JPEG (libjpeg's error_exit longjmps the same way).

struct JpegError {
  jpeg_error_mgr mgr{};
  std::jmp_buf jump{};
  char message[kMessageSize] = "";
};

void JpegErrorExit(j_common_ptr info) {
  auto* e = reinterpret_cast<JpegError*>(info->err);
  char text[JMSG_LENGTH_MAX];
  (*info->err->format_message)(info, text);
  std::snprintf(e->message, sizeof(e->message), "%s", text);
  std::longjmp(e->jump, 1);
}

void JpegQuiet(j_common_ptr) {}

JpegError* InitJpegError(JpegError* e) {
  jpeg_std_error(&e->mgr);
  e->mgr.error_exit = JpegErrorExit;
  e->mgr.output_message = JpegQuiet;
  return e;
}

// `rgb`: 1 or 3 channels per pixel, rows packed.
bool EncodeJpeg(const uint8_t* rgb, int w, int h, int channels, int quality,
                std::vector<uint8_t>* out, JpegError* e) {
  jpeg_compress_struct c{};
  unsigned char* mem = nullptr;
  unsigned long size = 0;  // NOLINT(runtime/int): libjpeg's type
  c.err = &InitJpegError(e)->mgr;
  if (setjmp(e->jump)) {
    jpeg_destroy_compress(&c);
    std::free(mem);
    return false;
  }
  jpeg_create_compress(&c);
  jpeg_mem_dest(&c, &mem, &size);
  c.image_width = static_cast<JDIMENSION>(w);
  c.image_height = static_cast<JDIMENSION>(h);
  c.input_components = channels;
  c.in_color_space = channels == 1 ? JCS_GRAYSCALE : JCS_RGB;
  jpeg_set_defaults(&c);
  jpeg_set_quality(&c, std::clamp(quality, 1, 100), TRUE);
  jpeg_start_compress(&c, TRUE);
  while (c.next_scanline < c.image_height) {
    JSAMPROW row = const_cast<JSAMPROW>(rgb + static_cast<size_t>(c.next_scanline) * w * channels);
    jpeg_write_scanlines(&c, &row, 1);
  }
  jpeg_finish_compress(&c);
  out->assign(mem, mem + size);
  jpeg_destroy_compress(&c);
  std::free(mem);
  return true;
}

bool DecodeJpeg(std::FILE* file, JpegError* e, std::vector<uint8_t>* pixels, int* w, int* h) {
  jpeg_decompress_struct d{};
  d.err = &InitJpegError(e)->mgr;
  if (setjmp(e->jump)) {
    jpeg_destroy_decompress(&d);
    return false;
  }
  jpeg_create_decompress(&d);
  jpeg_stdio_src(&d, file);
  jpeg_read_header(&d, TRUE);
  d.out_color_space = JCS_RGB;  // grey and YCbCr; a CMYK JPEG is refused by libjpeg
  jpeg_start_decompress(&d);
  *w = static_cast<int>(d.output_width);
  *h = static_cast<int>(d.output_height);
  pixels->resize(static_cast<size_t>(*w) * *h * 3);
  while (d.output_scanline < d.output_height) {
    JSAMPROW row = pixels->data() + static_cast<size_t>(d.output_scanline) * *w * 3;
    jpeg_read_scanlines(&d, &row, 1);
  }
  jpeg_finish_decompress(&d);
  jpeg_destroy_decompress(&d);
  return true;
}

// ---- TIFF (the handlers are the file's own, not libtiff's global ones that
// GDAL uses too).

int TiffError(TIFF*, void* user, const char* module, const char* fmt, va_list ap) {
  auto* message = static_cast<char*>(user);
  if (message[0] == '\0') {
    char text[kMessageSize];
    std::vsnprintf(text, sizeof(text), fmt, ap);
    std::snprintf(message, kMessageSize, "%.48s%s%.160s", module ? module : "", module ? ": " : "",
                  text);
  }
  return 1;
}

int TiffWarning(TIFF*, void*, const char*, const char*, va_list) { return 1; }

bool DecodeTiff(const std::string& path, char* message, std::vector<uint8_t>* pixels, int* w,
                int* h) {
  // libtiff allocates what a strip's or tile's byte count claims: a few bytes
  // of a TIFF claimed 1.9 GB (scripts/fuzz.sh). No single allocation may
  // exceed 8 bytes per declared pixel (16-bit RGBA) and 64 MB.
  const std::optional<ImageHeaderSize> size = ReadImageHeaderSize(path);
  const double declared = size ? static_cast<double>(size->width) * size->height : 0.0;
  TIFFOpenOptions* options = TIFFOpenOptionsAlloc();
  TIFFOpenOptionsSetMaxSingleMemAlloc(options, static_cast<tmsize_t>(8 * declared + (64 << 20)));
  TIFFOpenOptionsSetErrorHandlerExtR(options, TiffError, message);
  TIFFOpenOptionsSetWarningHandlerExtR(options, TiffWarning, nullptr);
  TIFF* tif = TIFFOpenExt(path.c_str(), "r", options);
  TIFFOpenOptionsFree(options);
  if (tif == nullptr) return false;
  uint32_t tw = 0, th = 0;
  TIFFGetField(tif, TIFFTAG_IMAGEWIDTH, &tw);
  TIFFGetField(tif, TIFFTAG_IMAGELENGTH, &th);
  std::vector<uint32_t> rgba(static_cast<size_t>(tw) * th);
  const bool ok = tw > 0 && th > 0 &&
                  TIFFReadRGBAImageOriented(tif, tw, th, rgba.data(), ORIENTATION_TOPLEFT, 0) == 1;
  TIFFClose(tif);
  if (!ok) return false;
  *w = static_cast<int>(tw);
  *h = static_cast<int>(th);
  pixels->resize(rgba.size() * 3);
  for (size_t i = 0; i < rgba.size(); ++i) {
    (*pixels)[3 * i + 0] = static_cast<uint8_t>(TIFFGetR(rgba[i]));
    (*pixels)[3 * i + 1] = static_cast<uint8_t>(TIFFGetG(rgba[i]));
    (*pixels)[3 * i + 2] = static_cast<uint8_t>(TIFFGetB(rgba[i]));
  }
  return true;
}

}  // namespace

void WriteImageAtomic(const std::string& path, const ImageU8& image, int jpeg_quality) {
  if (image.empty() || (image.channels != 1 && image.channels != 3 && image.channels != 4)) {
    throw std::invalid_argument("WriteImageAtomic: need a 1-, 3- or 4-channel image");
  }
  // Encoded in memory, then written through core's atomic writer, so a full
  // disk is one error naming the file and its cause (and no codec prints).
  const std::string ext = LowerExtension(path);
  std::vector<uint8_t> bytes;
  if (ext == ".png") {
    PngContext c;
    c.out = &bytes;
    if (!EncodePng(image, &c)) throw BadInput(path, std::string("cannot encode PNG: ") + c.message);
  } else if (ext == ".jpg" || ext == ".jpeg") {
    std::vector<uint8_t> rgb;
    const uint8_t* src = image.data.data();
    int channels = image.channels;
    if (channels == 4) {  // JPEG has no alpha
      rgb.resize(static_cast<size_t>(image.width) * image.height * 3);
      for (size_t i = 0, n = rgb.size() / 3; i < n; ++i)
        std::memcpy(&rgb[3 * i], &image.data[4 * i], 3);
      src = rgb.data();
      channels = 3;
    }
    JpegError e;
    if (!EncodeJpeg(src, image.width, image.height, channels, jpeg_quality, &bytes, &e))
      throw BadInput(path, std::string("cannot encode JPEG: ") + e.message);
  } else {
    throw BadInput(path, "cannot encode image: the extension must be .png, .jpg or .jpeg");
  }
  WriteFileAtomic(path,
                  std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()));
}

ImageU8 ReadPhotoScaled(const std::string& path, double scale) {
  const std::optional<ImageFormat> format = RequireDecodableSize(path);
  std::vector<uint8_t> pixels;
  int w = 0, h = 0;
  bool ok = false;
  std::string why;
  if (format == ImageFormat::kTiff) {
    char message[kMessageSize] = "";
    ok = DecodeTiff(path, message, &pixels, &w, &h);
    why = message;
  } else if (format == ImageFormat::kPng || format == ImageFormat::kJpeg) {
    std::FILE* file = std::fopen(path.c_str(), "rb");
    if (file == nullptr)
      throw BadInput(path, std::string("cannot read image: ") + std::strerror(errno));
    if (format == ImageFormat::kPng) {
      PngContext c;
      std::vector<png_bytep> rows;
      ok = DecodePng(file, &c, &pixels, &rows, &w, &h);
      why = c.message;
    } else {
      JpegError e;
      ok = DecodeJpeg(file, &e, &pixels, &w, &h);
      why = e.message;
    }
    std::fclose(file);
  } else {  // missing or empty (RequireDecodableSize refused the other formats)
    std::error_code ec;
    throw BadInput(path, std::filesystem::exists(path, ec) ? "cannot read image: the file is empty"
                                                           : "cannot read image: no such file");
  }
  if (!ok || w <= 0 || h <= 0) {
    throw BadInput(path, std::string("cannot decode the ") + ImageFormatName(*format) +
                             (why.empty() ? std::string() : ": " + why));
  }
  cv::Mat mat(h, w, CV_8UC3, pixels.data());
  if (scale > 0 && scale < 0.999) {
    const int sw = std::max(1, static_cast<int>(std::lround(w * scale)));
    const int sh = std::max(1, static_cast<int>(std::lround(h * scale)));
    cv::Mat small;
    cv::resize(mat, small, cv::Size(sw, sh), 0, 0, cv::INTER_AREA);
    mat = small;
  }
  ImageU8 img(mat.cols, mat.rows, 3);
  for (int y = 0; y < mat.rows; ++y) {
    std::memcpy(img.Pixel(0, y), mat.ptr<uint8_t>(y), static_cast<size_t>(mat.cols) * 3);
  }
  return img;
}

}  // namespace geoalign
