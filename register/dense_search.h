#pragma once
// The dense stage of registration, for pairs whose local features do not
// correspond (another year, NIR against RGB, a render against a satellite):
// the orientation fields of both sides (register/orientation_field.h) are
// correlated by FFT over every translation, for each rotation and scale
// hypothesis, at a coarse level where the query's inscribed disc spans
// `template_px` level pixels; the strongest distinct peaks are then refined by
// dense least squares (Ceres) at finer levels.
//
// Frames as register.h: "query" and "satellite" pixels at full resolution.

#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <tuple>
#include <vector>

#include <opencv2/core.hpp>

#include "core/image.h"
#include "core/transforms.h"
#include "register/options.h"
#include "register/orientation_field.h"
#include "register/similarity_fit.h"

namespace geoalign {

struct DenseCandidate {
  Sim2 satellite_from_query;
  double score = 0;  // normalised correlation at the search level
  // score x radius / (2 sigma): the correlation over the square root of the
  // template's independent samples, so small templates, which correlate
  // highly by chance, do not crowd out the right scale. Candidates are ranked by it.
  double significance = 0;
  int level = 0;
  double rotation_deg = 0;  // the hypothesis tried (CCW on screen)
  double scale = 0;         // the hypothesis tried (satellite px per query px)
};

// Satellite orientation fields per pyramid level and region, with their FFT
// correlators, kept for further queries against the same raster. Thread-safe.
class IndexDiskCache;

// The fields (not their spectra, which take a DFT to remake) also go to
// `disk` when given (register/index_cache.h; it outlives this).
class DenseLevelCache {
 public:
  explicit DenseLevelCache(const RasterSource& satellite, IndexDiskCache* disk = nullptr)
      : satellite_(satellite), disk_(disk) {}
  struct Level {
    int level = 0;
    cv::Rect region_full;  // satellite pixels covered (level pixel 0 at its corner)
    cv::Mat field;
    std::unique_ptr<FieldCorrelator> correlator;
  };
  const Level& Get(int level, const cv::Rect& region_in, double tensor_sigma_px,
                   int max_template_px, FftRoute route = FftRoute::kFftwEstimate);

 private:
  const RasterSource& satellite_;
  IndexDiskCache* disk_;
  std::mutex mu_;
  std::map<std::tuple<int, int, int, int, int, int, int, int>, std::unique_ptr<Level>> levels_;
};

// The search. `query_grey` CV_8U at full resolution, `query_mask` (empty = all
// valid); `region_full` the satellite pixels searched (empty = all); the
// scale and rotation hypotheses (satellite px per query px; degrees CCW).
// Candidates best first, distinct (options.candidates, then one for each
// octave of scale not yet represented).
std::vector<DenseCandidate> DenseSearch(const cv::Mat& query_grey, const cv::Mat& query_mask,
                                        const RasterSource& satellite, const cv::Rect& region_in,
                                        const std::vector<double>& scales,
                                        const std::vector<double>& rotations_deg,
                                        const DenseSearchOptions& options, DenseLevelCache* cache);

struct DenseRefinement {
  bool success = false;
  Sim2 satellite_from_query;
  double agreement = 0;  // FieldAgreement at the refined pose
  // agreement x sqrt(effective independent samples): the samples divided by
  // the field's correlation area (4 pi sigma^2). Comparable across scales,
  // where the agreement of a small footprint is high by chance.
  double significance = 0;
  int num_samples = 0;
  int num_agreeing = 0;
  double rms = 0;
  double level_factor = 1;  // satellite pixels per level pixel of the refinement
  // 1-sigma of the query centre's landing point (satellite px), the scale and
  // the rotation: the alignment's covariance, its variance times the samples
  // per independent one (the field's correlation area 4 pi sigma^2 over the
  // sample spacing squared).
  SimilarityUncertainty uncertainty;
};

// Dense refinement of `initial` at the level where the query's inscribed disc
// spans about `target_diameter_px` (never finer than the query's detail nor
// the satellite's full resolution), on a satellite crop around the footprint.
DenseRefinement RefineDense(const cv::Mat& query_grey, const cv::Mat& query_mask,
                            const RasterSource& satellite, const Sim2& initial,
                            double target_diameter_px, double tensor_sigma_px,
                            const FieldAlignOptions& options);

// RefineDense coarse then fine, as both the dense stage and the polish of a
// feature answer refine: first where the disc spans ~160 px (sigma 2), whose
// wider basin corrects a pose off in scale or rotation, then ~512 px (sigma
// 1.5) from there (from `initial` when the coarse pass failed). The fine
// result, or the coarse one when the fine pass failed.
DenseRefinement RefineDenseCoarseToFine(const cv::Mat& query_grey, const cv::Mat& query_mask,
                                        const RasterSource& satellite, const Sim2& initial,
                                        const FieldAlignOptions& options);

}  // namespace geoalign
