#pragma once
// register/ internal: the registration of one query (register.h Register()),
// in files along its stages: the search (search.cc), the verification at full
// detail (verify.cc), the answer of the features and its polish (register.cc),
// the dense stage (dense_stage.cc); the gates in gate.h.

#include <map>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "core/progress.h"
#include "core/timer.h"
#include "core/transforms.h"
#include "register/dense_search.h"
#include "register/features.h"
#include "register/register.h"
#include "register/satellite_levels.h"
#include "register/similarity_fit.h"

namespace geoalign::internal {

// rotation_deg (CCW on screen) of a pixel-frame similarity (y down).
double RotationDegOf(const Sim2& s);

// Are two hypotheses the same answer (same place, rotation and scale)?
bool SameAnswer(const Sim2& a, const Sim2& b, const Eigen::Vector2d& query_center, double tol_px);

// How far b moves a qw x qh query from where a puts it: the most at its
// corners and centre (satellite px).
double LargestMove(const Sim2& a, const Sim2& b, int qw, int qh);

// Ranking score of a verified hypothesis: inliers weighted by the dense agreement.
inline double HypothesisScore(int inliers, double dense, double floor) {
  return inliers * std::max(dense, floor);
}

// The pixels of the square [c - reach, c + reach] that lie on a w x h raster.
cv::Rect WindowAround(const Eigen::Vector2d& c, double reach, int w, int h);

struct QueryLevel {
  double factor = 1;  // working pixels per query pixel
  cv::Mat grey;
  cv::Mat mask;
  FeatureSet features;
};

// The outcome of the verification of one hypothesis at full detail.
struct FineResult {
  bool success = false;
  Sim2 satellite_from_query;
  int num_matches = 0;
  int num_inliers = 0;
  double rms_sat_px = 0;          // satellite pixels (full resolution)
  double rms_crop_px = 0;         // crop pixels
  double second_place_ratio = 0;  // by score (inliers x dense)
  double dense_score = 0;
  std::vector<Correspondence> inliers;
  // log10 NFA of the inliers among the guided matches for this hypothesis
  // alone (a match of an unrelated image lands anywhere in its first-pass
  // window); the caller adds the hypotheses tried.
  double log10_nfa_local = 0;
};

// One scale hypothesis of the search: the satellite level and region, the
// query's working size.
struct SearchLevel {
  double scale = 1;  // satellite px per query px tried
  int level = 0;
  double factor = 1;        // satellite full pixels per level pixel
  double query_factor = 1;  // query working pixels per query pixel
  cv::Rect region;          // satellite pixels searched (empty = all)
};

// A match's vote (generalised Hough) for the landing point of the query centre.
struct Vote {
  Eigen::Vector2d src, dst, centre;  // query working px, satellite level px, level px
  double angle_deg;                  // pixel-frame angle (CCW on screen = minus this)
};

// A search fit of one vote peak: the full-frame model and its inliers among
// the sector's matches.
struct SearchFit {
  Sim2 model;  // satellite_from_query
  int inliers = 0;
  double rms = 0;  // level pixels
};

// The satellite crop of a verification: at crop_factor satellite pixels per
// crop pixel.
struct VerifyCrop {
  double factor = 1;
  cv::Mat crop, crop_mask;
  Sim2 full_from_crop;
};

// The guided matching and fitting of a verification (crop <- warped query).
struct GuidedFit {
  SimilarityFit fit;
  std::vector<Match> matches;
  std::vector<Eigen::Vector2d> src, dst;  // warped-query crop px, crop px
  Sim2 correction;
  // The in-window second place (another place inside the window), if any:
  // its correction (crop <- warped query) and inliers.
  std::optional<Sim2> second_correction;
  int second_inliers = 0;
};

// A dense-stage pose after refinement.
struct RefinedPose {
  DenseRefinement r;
  double search_score;
};

// The dense answer fitted again without the query's darkest share.
struct LitCheck {
  double shadow_move = 0;           // satellite px between the answer and the lit fit
  double lit_shift = 0;             // the same, before a restart
  double restart_significance = 0;  // > 0: the restart from the lit fit replaced the answer
};

class Registrar {
 public:
  Registrar(const ImageU8& query, const ImageU8& query_mask, SatelliteIndex* index,
            const RegistrationHints& hints, const RegisterOptions& options,
            const ProgressCallback& progress);

  RegistrationReport Run();

 private:
  struct Candidate {
    Sim2 model;
    int inliers = 0;
    double rms_level_px = 0;
    double level_factor = 1;
    int hypothesis = -1;
  };

  // register.cc: the modes and the answer of the features.
  void RunPrior(RegistrationReport* report, FineResult* best, double* second_ratio);
  void RunSearch(RegistrationReport* report, FineResult* best, double* second_ratio);
  std::vector<Candidate> DistinctCandidates();
  std::vector<std::pair<FineResult, int>> VerifyCandidates(const std::vector<Candidate>& distinct,
                                                           RegistrationReport* report);
  void FeatureAnswer(const FineResult& best, double second_ratio, RegistrationReport* report);
  RegistrationUncertainty FeatureUncertainty(const FineResult& best) const;
  void PolishDense(RegistrationReport* report);

  // search.cc
  const QueryLevel& QueryAt(double factor);
  std::vector<double> ScaleHypotheses() const;
  std::vector<double> SectorCentres() const;
  double SectorHalfWidth() const;
  bool PlausibleScale(double s) const;
  // How far two fits of one answer may lie apart (satellite px) at scale s:
  // max_polish_shift_px, and at least 1.5 query px.
  double MaxFitShift(double s) const { return std::max(o_.max_polish_shift_px, 1.5 * s); }
  bool InsidePrior(const Sim2& m, double slack_px) const;
  void Search(RegistrationReport* report);
  bool PlanSearchLevel(double s, double w, SearchLevel* out) const;
  std::vector<Vote> CollectVotes(const QueryLevel& ql, const SatelliteLevels::Level& sl,
                                 const std::vector<Match>& matches,
                                 const Eigen::Vector2d& qc_work) const;
  int SearchSector(const SearchLevel& lv, const std::vector<Vote>& votes, double centre,
                   double half_width, double cell, RegistrationReport* report);
  std::optional<SearchFit> FitVotePeak(const SearchLevel& lv,
                                       const std::vector<Eigen::Vector2d>& src,
                                       const std::vector<Eigen::Vector2d>& dst,
                                       const std::vector<Eigen::Vector2d>& all_src,
                                       const std::vector<Eigen::Vector2d>& all_dst, size_t peak,
                                       double centre, double half_width) const;

  // verify.cc
  FineResult Verify(const Sim2& satellite_from_query, double radius_sat_px,
                    double angular_tolerance_rad);
  bool ReadVerifyCrop(const Sim2& satellite_from_query, double radius_sat_px,
                      VerifyCrop* out) const;
  bool GuidedMatchAndFit(const FeatureSet& wq_features, const FeatureSet& sat_features,
                         const Eigen::Vector2d& centre_crop, double r0,
                         double angular_tolerance_rad, GuidedFit* g) const;
  void FindSecondPlace(const Eigen::Vector2d& centre_crop, double r0, GuidedFit* g) const;

  // The query's mask without its darkest o_.fields_dark_fraction (computed once).
  const cv::Mat& LitMask();

  // dense_stage.cc
  void DenseStage(RegistrationReport* report);
  std::vector<double> DenseScales(double* hi) const;
  std::vector<double> DenseRotations() const;
  std::vector<RefinedPose> RefineDenseCandidates(const std::vector<DenseCandidate>& candidates,
                                                 RegistrationReport* report);
  LitCheck CheckWithoutShadows(double max_shift, DenseRefinement* best);
  void DenseGate(const std::vector<RefinedPose>& refined, const DenseRefinement& best,
                 double shadow_move, double lit_shift, double restart_significance,
                 double max_shift, RegistrationReport* report);

  SatelliteLevels& levels_;
  const RasterSource& sat_;
  const RegistrationHints& hints_;
  const RegisterOptions& o_;
  const ProgressCallback& progress_;
  cv::Mat query_bgr_, query_grey_, query_mask_;
  std::optional<cv::Mat> lit_mask_;
  Eigen::Vector2d query_center_;
  double valid_area_ = 0;
  std::map<long, QueryLevel> query_levels_;
  std::map<std::string, double> timings_;
  std::vector<Candidate> candidates_;
  // log10 of the hypotheses the verification's answer was chosen among:
  // scale levels x rotation sectors x vote cells the search tried, times the
  // candidates verified (0 in prior mode: one hypothesis, its window).
  double log10_tests_ = 0;
  double search_tests_ = 0;
  // The dense stage's region (empty: the whole raster) and rotations x scales.
  cv::Rect dense_region_;
  double dense_tests_ = 1;
};

}  // namespace geoalign::internal
