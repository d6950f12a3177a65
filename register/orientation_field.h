#pragma once
// A dense, modality-robust description of image structure, for registration
// across sources (another year, NIR against RGB, a render against a
// satellite): the orientation of the local structure tensor as a doubled-angle
// vector, normalised by the tensor's energy. Per pixel (cos 2t, sin 2t) x
// coherence: the direction is the edge orientation modulo 180 degrees, the
// length (0..1) how one-directional the structure is. Tones, contrast and
// contrast polarity do not enter (as in the CFOG / HOPC descriptors of
// multimodal remote-sensing registration, with one complex channel).
//
// Two uses: a search over translations by FFT correlation (FieldCorrelator),
// and a dense least-squares refinement of a similarity with Ceres
// (AlignFields). Frames: "reference" and "template" pixels of the two fields
// (x right, y down, pixel centres at integers).

#include <map>
#include <memory>
#include <mutex>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "core/transforms.h"
#include "register/options.h"

namespace geoalign {

// CV_32FC2 field of `grey` (CV_8U or CV_32F). Gradients after a Gaussian blur
// of `gradient_sigma_px`; the tensor smoothed by `tensor_sigma_px` (the
// alignment tolerance of the field). 0 where `mask` == 0 (empty = all valid),
// and within 2 px of the mask's edge, whose fill would make edges of its own.
cv::Mat ComputeOrientationField(const cv::Mat& grey, const cv::Mat& mask, double gradient_sigma_px,
                                double tensor_sigma_px);

// The FFTs of the correlation: FFTW3 (single precision; plans made once per
// size, FFTW_MEASURE or FFTW_ESTIMATE) or OpenCV's dft. The same math either
// way; the score maps agree to floating-point rounding.
enum class FftRoute { kFftwMeasure, kFftwEstimate, kOpenCv };

// Normalised correlation Re(sum ref(p + t) conj(tpl(p))) / sqrt(E_tpl E_ref(t))
// of template fields against one reference field, for every placement of the
// template's centre inside the reference. The reference's spectra are
// computed once; each template costs the real DFTs of its two channels (over
// its own rows) and one real inverse of the padded size.
class FieldCorrelator {
 public:
  // Templates up to `max_template` pixels. FFTW's plans are made here (and
  // per template height on first use), under a process-wide lock: FFTW's
  // planner is not thread-safe, its execution is.
  FieldCorrelator(const cv::Mat& reference_field, cv::Size max_template,
                  FftRoute route = FftRoute::kFftwEstimate);
  ~FieldCorrelator();
  FieldCorrelator(const FieldCorrelator&) = delete;
  FieldCorrelator& operator=(const FieldCorrelator&) = delete;
  // `templ` CV_32FC2, zero outside its valid disc of `radius_px` about
  // `centre`. Returns CV_32F of the reference's size: the score with the
  // template's centre at that reference pixel (0 where the reference under the
  // disc is nearly empty). Thread-safe.
  cv::Mat Correlate(const cv::Mat& templ, const cv::Point2d& centre, double radius_px) const;
  cv::Size reference_size() const { return ref_size_; }
  cv::Size dft_size() const { return dft_size_; }
  FftRoute route() const { return route_; }

 private:
  struct Fftw;  // plans and spectra (orientation_field.cc)
  cv::Mat InverseRootEnergyUnderDisc(double radius_px) const;
  // The unnormalised circular correlation (dft_size_, CV_32F) by each route.
  cv::Mat CorrelationOpenCv(const std::vector<cv::Mat>& tpl_planes) const;
  FftRoute route_;
  std::unique_ptr<Fftw> fftw_;
  cv::Size ref_size_, dft_size_;
  // Real CCS-packed spectra (CV_32F) of the reference's two channels and of |ref|^2.
  cv::Mat ref_spectrum_c_, ref_spectrum_s_;
  cv::Mat energy_spectrum_;
  double mean_energy_ = 0;
  mutable std::mutex energy_mu_;
  mutable std::map<long, cv::Mat> energy_maps_;  // by 4 x radius
};

struct FieldPeak {
  cv::Point location;
  double score = 0;
};
// The `count` highest local maxima of a score map, at least `min_distance_px` apart.
std::vector<FieldPeak> FindFieldPeaks(const cv::Mat& score, int count, double min_distance_px);

struct FieldAlignment {
  bool success = false;
  Sim2 reference_from_template;
  double agreement = 0;  // FieldAgreement at the result
  int num_samples = 0;
  int num_agreeing = 0;  // samples whose orientations agree within ~25 degrees
  double rms = 0;        // RMS field difference of the samples
  // Covariance of (a, b, tx, ty) (reference = [a -b; b a] template + t) at
  // the result: ceres::Covariance times the residual variance, as if the
  // samples were independent; they lie every sample_stride template pixels.
  bool has_covariance = false;
  Eigen::Matrix4d covariance = Eigen::Matrix4d::Zero();
  int sample_stride = 1;
};

// Agreement of two fields under `reference_from_template`: the correlation
// coefficient (about the means, so a dominant orientation shared by both sides
// does not count) over the template's pixels whose image lies inside the
// reference: about 0 for unrelated structure, 1 for identical fields.
// `num_samples`: template pixels where both fields are coherent (> 0.2);
// `num_agreeing`: those whose orientations agree within 25 degrees.
double FieldAgreement(const cv::Mat& templ, const cv::Mat& reference,
                      const Sim2& reference_from_template, int* num_samples = nullptr,
                      int* num_agreeing = nullptr);

// Dense least squares (Ceres, Huber) of the similarity that maps the template
// field onto the reference field, from `initial` (which must lie within about
// the fields' smoothing of the answer). The template's orientation vectors are
// rotated by twice the similarity's angle.
FieldAlignment AlignFields(const cv::Mat& templ, const cv::Mat& reference, const Sim2& initial,
                           const FieldAlignOptions& options);

}  // namespace geoalign
