#include "register/image_util.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/error.h"

namespace geoalign {

static_assert(cv::INTER_AREA == 3, "image_util.h's ResizeArea default");

cv::Mat MatFromImageU8(const ImageU8& image) {
  if (image.empty()) return cv::Mat();
  const int type = CV_8UC(image.channels);
  cv::Mat wrapped(image.height, image.width, type, const_cast<uint8_t*>(image.data.data()));
  cv::Mat out;
  if (image.channels == 3) {
    cv::cvtColor(wrapped, out, cv::COLOR_RGB2BGR);
  } else if (image.channels == 4) {
    cv::cvtColor(wrapped, out, cv::COLOR_RGBA2BGRA);
  } else {
    out = wrapped.clone();
  }
  return out;
}

ImageU8 ImageU8FromMat(const cv::Mat& mat) {
  if (mat.empty()) return ImageU8();
  cv::Mat m8;
  if (mat.depth() != CV_8U) {
    mat.convertTo(m8, CV_8U, mat.depth() == CV_16U ? 1.0 / 257.0 : 1.0);
  } else {
    m8 = mat;
  }
  cv::Mat rgb;
  if (m8.channels() == 3) {
    cv::cvtColor(m8, rgb, cv::COLOR_BGR2RGB);
  } else if (m8.channels() == 4) {
    cv::cvtColor(m8, rgb, cv::COLOR_BGRA2RGBA);
  } else {
    rgb = m8.isContinuous() ? m8 : m8.clone();
  }
  if (!rgb.isContinuous()) rgb = rgb.clone();
  ImageU8 out(rgb.cols, rgb.rows, rgb.channels());
  std::memcpy(out.data.data(), rgb.data, out.data.size());
  return out;
}

cv::Mat GreyOf(const cv::Mat& image) {
  if (image.channels() == 1) return image;
  cv::Mat grey;
  cv::cvtColor(image, grey, image.channels() == 4 ? cv::COLOR_BGRA2GRAY : cv::COLOR_BGR2GRAY);
  return grey;
}

cv::Mat NormalizeForMatching(const cv::Mat& image, const cv::Mat& mask, double clip_limit,
                             int tile_px) {
  cv::Mat grey = image.channels() == 1 ? image.clone() : GreyOf(image);
  if (!mask.empty()) {
    const cv::Scalar mean = cv::mean(grey, mask);
    cv::Mat invalid;
    cv::bitwise_not(mask, invalid);
    grey.setTo(cv::Scalar(mean[0]), invalid);
  }
  if (clip_limit > 0) {
    const int tiles_x = std::max(1, (grey.cols + tile_px / 2) / std::max(8, tile_px));
    const int tiles_y = std::max(1, (grey.rows + tile_px / 2) / std::max(8, tile_px));
    cv::Ptr<cv::CLAHE> clahe = cv::createCLAHE(clip_limit, cv::Size(tiles_x, tiles_y));
    cv::Mat out;
    clahe->apply(grey, out);
    return out;
  }
  return grey;
}

Sim2 FullFromLevel(double f, const Eigen::Vector2d& origin_full) {
  return Sim2(f, 0.0, origin_full + Eigen::Vector2d::Constant(0.5 * f - 0.5));
}

Sim2 ResizedFromFull(double g) { return Sim2(g, 0.0, Eigen::Vector2d::Constant(0.5 * g - 0.5)); }

cv::Mat ResizeArea(const cv::Mat& img, double g, int interp) {
  if (std::abs(g - 1.0) < 1e-9) return img.clone();
  // Size() with fx = fy = g: OpenCV then maps exactly x_small = (x + 0.5) g - 0.5
  // in both axes (an explicit rounded size would make the scale anisotropic).
  cv::Mat out;
  cv::resize(img, out, cv::Size(), g, g,
             g < 1 || interp == cv::INTER_NEAREST || interp == cv::INTER_CUBIC ? interp
                                                                               : cv::INTER_LINEAR);
  return out;
}

cv::Mat ErodeMask(const cv::Mat& mask, int px) {
  if (mask.empty() || px <= 0) return mask;
  cv::Mat out;
  cv::erode(mask, out, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(2 * px + 1, 2 * px + 1)));
  return out;
}

cv::Mat WithoutDarkest(const cv::Mat& grey_in, const cv::Mat& mask, double dark_fraction) {
  if (dark_fraction <= 0) return mask;
  cv::Mat grey;
  cv::GaussianBlur(GreyOf(grey_in), grey, cv::Size(0, 0), 1.0);
  const cv::Mat valid = mask.empty() ? cv::Mat(grey.size(), CV_8U, cv::Scalar(255)) : mask;
  int hist[256] = {0};
  int total = 0;
  for (int y = 0; y < grey.rows; ++y) {
    const uint8_t* g = grey.ptr<uint8_t>(y);
    const uint8_t* m = valid.ptr<uint8_t>(y);
    for (int x = 0; x < grey.cols; ++x) {
      if (m[x]) ++hist[g[x]], ++total;
    }
  }
  const double want = dark_fraction * total;
  int threshold = 0, below = 0;
  while (threshold < 255 && below + hist[threshold] <= want) below += hist[threshold++];
  cv::Mat dark;
  cv::compare(grey, threshold, dark, cv::CMP_LT);
  cv::morphologyEx(dark, dark, cv::MORPH_OPEN,
                   cv::getStructuringElement(cv::MORPH_RECT, cv::Size(3, 3)));
  cv::Mat out;
  cv::bitwise_and(valid, ~dark, out);
  return out;
}

cv::Rect2d FootprintBounds(const Sim2& satellite_from_query, int qw, int qh) {
  double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
  for (const Eigen::Vector2d& c :
       {Eigen::Vector2d(-0.5, -0.5), Eigen::Vector2d(qw - 0.5, -0.5),
        Eigen::Vector2d(-0.5, qh - 0.5), Eigen::Vector2d(qw - 0.5, qh - 0.5)}) {
    const Eigen::Vector2d p = satellite_from_query * c;
    x0 = std::min(x0, p.x());
    y0 = std::min(y0, p.y());
    x1 = std::max(x1, p.x());
    y1 = std::max(y1, p.y());
  }
  return cv::Rect2d(x0, y0, x1 - x0, y1 - y0);
}

double GradientAgreement(const cv::Mat& grey_a, const cv::Mat& grey_b, const cv::Mat& mask,
                         double sigma_px) {
  if (grey_a.empty() || grey_a.size() != grey_b.size()) return 0;
  auto doubled = [&](const cv::Mat& g, cv::Mat* c2, cv::Mat* s2, cv::Mat* mag) {
    cv::Mat f;
    g.convertTo(f, CV_32F);
    if (sigma_px > 0) cv::GaussianBlur(f, f, cv::Size(0, 0), sigma_px);
    cv::Mat gx, gy;
    cv::Sobel(f, gx, CV_32F, 1, 0, 3);
    cv::Sobel(f, gy, CV_32F, 0, 1, 3);
    cv::magnitude(gx, gy, *mag);
    // m^2 (cos 2t, sin 2t) = (gx^2 - gy^2, 2 gx gy); divided by m: m (cos 2t, sin 2t).
    cv::Mat inv = 1.0 / (*mag + 1e-6f);
    *c2 = (gx.mul(gx) - gy.mul(gy)).mul(inv);
    *s2 = (2 * gx.mul(gy)).mul(inv);
  };
  cv::Mat ca, sa, ma, cb, sb, mb;
  doubled(grey_a, &ca, &sa, &ma);
  doubled(grey_b, &cb, &sb, &mb);
  cv::Mat valid = mask.empty() ? cv::Mat(grey_a.size(), CV_8U, cv::Scalar(255)) : mask;
  // Away from the mask's edge (the fill there makes edges of its own).
  cv::erode(valid, valid, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(5, 5)));
  cv::Mat num = ca.mul(cb) + sa.mul(sb);  // m_a m_b cos 2(ta - tb)
  cv::Mat den = ma.mul(mb);
  const cv::Mat invalid = valid == 0;
  num.setTo(0, invalid);
  den.setTo(0, invalid);
  const double d = cv::sum(den)[0];
  return d > 0 ? cv::sum(num)[0] / d : 0.0;
}

}  // namespace geoalign
