// FitGpsPrior on generated cameras with known truth: a levelled model, a
// metric scale, a heading and a shift, GPS fixes with chosen errors.
#include "reconstruct/gps_prior.h"

#include <cmath>
#include <vector>

#include <gtest/gtest.h>

namespace geoalign {
namespace {

constexpr double kLat0 = 38.985, kLon0 = -107.886, kH0 = 2480.0;

// lat, lon, h whose ENU (at kLat0, kLon0, kH0) is `enu`: Newton on EcefFromLla.
Eigen::Vector3d LlaFromEnu(const Eigen::Vector3d& enu) {
  const Rigid3 enu_from_ecef = EnuFromEcef(kLat0, kLon0, kH0);
  Eigen::Vector3d lla(kLat0, kLon0, kH0);
  for (int it = 0; it < 5; ++it) {
    const Eigen::Vector3d d = enu - enu_from_ecef * EcefFromLla(lla.x(), lla.y(), lla.z());
    lla += Eigen::Vector3d(d.y() / 111132.0, d.x() / (111320.0 * std::cos(RadFromDeg(lla.x()))),
                           d.z());
  }
  return lla;
}

struct Flight {
  std::vector<Eigen::Vector3d> leveled, lla, true_enu;
  Sim3 enu_from_leveled;
};

// A 3 x 5 grid flight 80 m up; scale 7.75 m per unit, heading 30 degrees.
// error_m(i) is camera i's GPS error (ENU metres).
template <typename ErrorFn>
Flight MakeFlight(ErrorFn error_m) {
  Flight f;
  f.enu_from_leveled =
      Sim3(7.75, Eigen::Quaterniond(Eigen::AngleAxisd(RadFromDeg(-30.0), Eigen::Vector3d::UnitZ())),
           Eigen::Vector3d(12.0, -7.0, 3.0));
  int i = 0;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 5; ++c, ++i) {
      const Eigen::Vector3d leveled((c - 2) * 3.5, (r - 1) * 3.5, 80.0 / 7.75);
      const Eigen::Vector3d enu = f.enu_from_leveled * leveled;
      f.leveled.push_back(leveled);
      f.true_enu.push_back(enu);
      f.lla.push_back(LlaFromEnu(enu + error_m(i)));
    }
  }
  return f;
}

// Where the fitted prior puts camera i, against the truth (both in the
// report's ENU frame).
Eigen::Vector3d PriorError(const GpsPriorReport& r, const Flight& f, int i) {
  const Rigid3 enu_from_ecef = EnuFromEcef(r.origin_lat_deg, r.origin_lon_deg, r.origin_h_m);
  const Eigen::Vector3d truth_lla = LlaFromEnu(f.true_enu[i]);
  const Eigen::Vector3d truth =
      enu_from_ecef * EcefFromLla(truth_lla.x(), truth_lla.y(), truth_lla.z());
  return r.enu_from_leveled * f.leveled[i] - truth;
}

TEST(GpsPrior, HeightErrorsDoNotMakeOutliers) {
  // Horizontal fixes within 0.3 m; the heights of five cameras off by 6 m and
  // one by 100 m (an altitude glitch). A camera's height says nothing about
  // its horizontal fix: all 15 stay in the horizontal fit.
  const Flight f = MakeFlight([](int i) {
    const double h = (i % 3 == 0) ? (i % 2 ? 6.0 : -6.0) : (i == 7 ? 100.0 : 0.0);
    return Eigen::Vector3d(0.3 * std::sin(1.7 * i), 0.3 * std::cos(2.3 * i), h);
  });
  const GpsPriorReport r = FitGpsPrior(f.leveled, f.lla);
  ASSERT_TRUE(r.success) << r.reason;
  EXPECT_EQ(r.num_inliers, 15);
  EXPECT_NEAR(r.scale / 7.75, 1.0, 0.01);
  EXPECT_NEAR(WrapDegrees180(r.heading_deg - 30.0), 0.0, 0.5) << r.heading_deg;
  EXPECT_LT(r.rms_residual_m, 0.5);
  // The heights: the median ignores the glitch (a mean would be 5 m up).
  for (int i = 0; i < 15; ++i) {
    const Eigen::Vector3d e = PriorError(r, f, i);
    EXPECT_LT(e.head<2>().norm(), 0.6) << i;
    EXPECT_LT(std::abs(e.z()), 1.0) << i;
  }
  // So does the ground-height mean (the 100 m camera is left out of it).
  const double ground_shift = r.camera_mean_enu.z() - r.scale * r.camera_mean_leveled.z() -
                              (r.enu_from_leveled.translation.z());
  EXPECT_LT(std::abs(ground_shift), 1.0);
}

TEST(GpsPrior, AHorizontalOutlierIsLeftOut) {
  const Flight f = MakeFlight([](int i) {
    return Eigen::Vector3d(i == 4 ? 30.0 : 0.2 * std::sin(1.1 * i), 0.2 * std::cos(0.7 * i), 0.0);
  });
  const GpsPriorReport r = FitGpsPrior(f.leveled, f.lla);
  ASSERT_TRUE(r.success) << r.reason;
  EXPECT_EQ(r.num_inliers, 14);
  EXPECT_GT(r.residuals_m[4], 25.0);
  EXPECT_NEAR(r.scale / 7.75, 1.0, 0.005);
  for (int i = 0; i < 15; ++i) {
    if (i != 4) {
      EXPECT_LT(PriorError(r, f, i).norm(), 0.5) << i;
    }
  }
}

}  // namespace
}  // namespace geoalign
