// The a-contrario gate (register/gate.h): its number of false alarms against
// direct combinatorics, its verdict and reason, and a same-site query with no
// overlap (the Turku tile next to the one searched) refused while a genuine
// query of that tile is accepted (skipped when ../shared/data is absent).
#include "register/gate.h"

#include <cmath>
#include <filesystem>
#include <string>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "register/image_util.h"
#include "register/memory_raster.h"
#include "register/register.h"
#include "tests/register/test_support.h"

namespace geoalign {
namespace {

TEST(Log10Nfa, IsTheCountOfChanceConsensusSets) {
  // 100 tests x (10 - 2) x C(10, 6) x C(6, 2) x 0.01^4 = 0.0252.
  EXPECT_NEAR(Log10Nfa(10, 6, 2, -2.0, 2.0), std::log10(100.0 * 8 * 210 * 15 * 1e-8), 1e-9);
  // More inliers of the same matches: less likely by chance.
  EXPECT_LT(Log10Nfa(200, 60, 2, -2.0, 6.0), Log10Nfa(200, 30, 2, -2.0, 6.0));
  // The same inliers among more matches, or more hypotheses tried: more likely.
  EXPECT_GT(Log10Nfa(400, 30, 2, -2.0, 6.0), Log10Nfa(200, 30, 2, -2.0, 6.0));
  EXPECT_NEAR(Log10Nfa(200, 30, 2, -2.0, 7.0) - Log10Nfa(200, 30, 2, -2.0, 6.0), 1.0, 1e-9);
  EXPECT_TRUE(std::isinf(Log10Nfa(10, 1, 2, -2.0, 0.0)));
  EXPECT_TRUE(std::isinf(Log10Nfa(5, 6, 2, -2.0, 0.0)));
}

TEST(Log10NormalTail, MatchesTheNormalDistribution) {
  EXPECT_NEAR(Log10NormalTail(0.0), std::log10(0.5), 1e-12);
  EXPECT_NEAR(Log10NormalTail(3.0), std::log10(1.3498980316e-3), 1e-6);
  // Past erfc's underflow, the asymptotic tail continues it.
  EXPECT_NEAR(Log10NormalTail(37.0),
              (-0.5 * 37 * 37 - std::log(37 * std::sqrt(2 * M_PI))) / std::log(10.0), 0.01);
  EXPECT_TRUE(std::isfinite(Log10NormalTail(60.0)));
  EXPECT_LT(Log10NormalTail(60.0), Log10NormalTail(37.0));
}

TEST(ConfidenceGate, AChanceConsensusIsRefusedAndSaysSo) {
  RegisterOptions o;
  GateInputs in;
  in.num_inliers = 200;
  in.inlier_ratio = 0.9;
  in.coverage = 0.9;
  in.residual_level_px = 0.1;
  in.dense_score = 0.9;
  in.scale = 1.0;
  in.log10_nfa = o.max_log10_nfa + 1;
  RegistrationReport r;
  ApplyConfidenceGate(o, {}, in, &r);
  EXPECT_EQ(r.status, "rejected");
  EXPECT_NE(r.reason.find("NFA"), std::string::npos) << r.reason;
  EXPECT_LT(r.confidence, 0.5);
  in.log10_nfa = o.max_log10_nfa;
  ApplyConfidenceGate(o, {}, in, &r);
  EXPECT_NEAR(r.confidence_terms["nfa"], 0.5, 1e-12);
  in.log10_nfa = o.max_log10_nfa + 1;
  o.nfa_gate = false;  // reported, not judged
  RegistrationReport off;
  ApplyConfidenceGate(o, {}, in, &off);
  EXPECT_EQ(off.status, "ok");
  EXPECT_EQ(off.confidence_terms.count("nfa"), 0u);
  EXPECT_EQ(off.confidence_terms["log10_nfa"], in.log10_nfa);
  o.max_log10_nfa = std::nan("");
  std::string error;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("max_log10_nfa"), std::string::npos) << error;
}

cv::Mat TurkuTile(const char* name) {
  const std::string path = std::string(GEOALIGN_SHARED_DATA_DIR) + "/sat_turku/" + name;
  if (!std::filesystem::exists(path)) return cv::Mat();
  const cv::Mat m = cv::imread(path, cv::IMREAD_COLOR);
  if (m.empty()) ADD_FAILURE() << "unreadable: " << path;
  return m;
}

// Turku tile 01 lies edge to edge east of tile 00 (the same fields, tracks and
// tree lines; no overlap): its query is refused, and says which test refused
// it; a query of tile 00 itself, toned, is accepted there.
TEST(ConfidenceGate, ASameSiteQueryWithNoOverlapIsRefused) {
  const cv::Mat tile00 = TurkuTile("sat_map_00.tif"), tile01 = TurkuTile("sat_map_01.tif");
  if (tile00.empty() || tile01.empty())
    GTEST_SKIP() << "no shared data at " << GEOALIGN_SHARED_DATA_DIR;
  const cv::Mat sat = tile00(cv::Rect(0, 0, 800, 800)).clone();
  MemoryRaster raster(sat);
  RegisterOptions options;
  options.dense_search = false;  // the features' gate (the dense stage costs seconds)
  SatelliteIndex index(raster, options);
  const int q = 360;
  auto toned = [](cv::Mat* m) { m->convertTo(*m, -1, 0.85, 12); };
  {
    cv::Mat query, mask;
    const Sim2 truth = Truth(0.6, 118.0, Eigen::Vector2d(420, 390), q, q);
    CutQuery(sat, truth, q, q, &query, &mask);
    toned(&query);
    const RegistrationReport r =
        Register(ImageU8FromMat(query), ImageU8FromMat(mask), raster, {}, options, nullptr, &index);
    ASSERT_TRUE(r.ok()) << r.reason;
    EXPECT_LT(MaxCornerError(r.satellite_from_query, truth, q, q), 3.0);
    EXPECT_LT(r.log10_nfa, options.max_log10_nfa);
  }
  {
    cv::Mat query, mask;
    CutQuery(tile01, Truth(0.6, 118.0, Eigen::Vector2d(420, 600), q, q), q, q, &query, &mask);
    toned(&query);
    const RegistrationReport r =
        Register(ImageU8FromMat(query), ImageU8FromMat(mask), raster, {}, options, nullptr, &index);
    EXPECT_EQ(r.status, "rejected")
        << "accepted a neighbouring tile at " << r.center_px.transpose() << " (inliers "
        << r.num_inliers << ", log10 NFA " << r.log10_nfa << ")";
    EXPECT_FALSE(r.reason.empty());
  }
}

}  // namespace
}  // namespace geoalign
