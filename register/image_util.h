#pragma once
// Conversions between core's ImageU8 and OpenCV, and the shared
// normalisation of both sides (grey + CLAHE). register/ internal (OpenCV types;
// also used by tests and benches, which link OpenCV themselves): callers
// outside register/ load queries with register/query_image.h.

#include <opencv2/core.hpp>

#include "core/image.h"
#include "core/transforms.h"

namespace geoalign {

// Deep copies. ImageU8 channels are RGB(A); cv::Mat channels are BGR(A).
cv::Mat MatFromImageU8(const ImageU8& image);
ImageU8 ImageU8FromMat(const cv::Mat& mat);

// Grey (BT.601) of a BGR, BGRA or grey image (a grey image is returned as is, not copied).
cv::Mat GreyOf(const cv::Mat& image);

// Grey (BT.601), then CLAHE (clip `clip_limit`, tiles of about `tile_px`).
// Pixels outside `mask` (when given) do not influence the histogram tiles
// much: they are filled with the mean of the valid pixels first.
cv::Mat NormalizeForMatching(const cv::Mat& image, const cv::Mat& mask, double clip_limit,
                             int tile_px);

// Dense agreement of two aligned grey images inside `mask`: the magnitude-
// weighted mean of cos(2 x the difference of their gradient directions), after
// a Gaussian blur of `sigma_px`. 1 = every edge parallel, about 0 for unrelated
// images. The doubled angle makes it invariant to contrast inversion (NIR vs
// RGB, another season), and it does not depend on tones at all.
double GradientAgreement(const cv::Mat& grey_a, const cv::Mat& grey_b, const cv::Mat& mask,
                         double sigma_px = 1.0);

// Pixel-centre conventions of resampled images. A level of factor f (full
// pixels per level pixel) whose window starts at full pixel `origin_full`:
// x_full = x0 + (x_level + 0.5) f - 0.5.
Sim2 FullFromLevel(double f, const Eigen::Vector2d& origin_full);
// An image resized by g (small pixels per full pixel): x_small = (x + 0.5) g - 0.5.
Sim2 ResizedFromFull(double g);
// Resize by g in both axes (area average when shrinking; `interp` otherwise),
// exactly as ResizedFromFull(g) maps pixels. A copy when g is 1.
cv::Mat ResizeArea(const cv::Mat& img, double g, int interp = 3 /* cv::INTER_AREA */);
// Erosion of a mask by `px` pixels (a square); the mask itself when empty or px <= 0.
cv::Mat ErodeMask(const cv::Mat& mask, int px);

// `mask` (empty = all valid) without the darkest `dark_fraction` of its valid
// pixels (of the grey image smoothed by 1 px; specks under 3 px kept): where a
// render or photo has its own shadows, which another acquisition's sun puts
// elsewhere. `mask` itself when dark_fraction <= 0.
cv::Mat WithoutDarkest(const cv::Mat& grey, const cv::Mat& mask, double dark_fraction);

// Bounding box (satellite pixels) of a qw x qh query's pixel area under
// satellite_from_query.
cv::Rect2d FootprintBounds(const Sim2& satellite_from_query, int qw, int qh);

}  // namespace geoalign
