#include "georef/geodesy.h"

#include <cmath>

#include <gtest/gtest.h>

namespace geoalign {
namespace {

double Dms(int d, int m, double s) { return d + m / 60.0 + s / 3600.0; }

TEST(UtmZoneFor, StandardZonesAndNorwaySvalbardExceptions) {
  EXPECT_EQ(UtmZoneFor(46.842, -91.994).zone, 15);
  EXPECT_EQ(UtmZoneFor(46.842, -91.994).Epsg(), 32615);
  EXPECT_EQ(UtmZoneFor(60.40, 22.46).Epsg(), 32634);
  EXPECT_EQ(UtmZoneFor(-33.86, 151.21).Epsg(), 32756);
  EXPECT_EQ(UtmZoneFor(60.0, 5.0).zone, 32);   // Norway exception (31 otherwise)
  EXPECT_EQ(UtmZoneFor(78.0, 10.0).zone, 33);  // Svalbard exception
  EXPECT_EQ(UtmZoneFor(85.0, 0.0).zone, 0);    // UPS north
  EXPECT_EQ(UtmZoneFor(85.0, 0.0).Epsg(), 32661);
  EXPECT_EQ(UtmZoneFor(-85.0, 0.0).Epsg(), 32761);
}

TEST(UtmFromWgs84, CentralMeridianOnEquatorIsFalseEasting) {
  const Eigen::Vector2d en = UtmFromWgs84(0.0, 3.0, {31, true});
  EXPECT_NEAR(en.x(), 500000.0, 1e-6);
  EXPECT_NEAR(en.y(), 0.0, 1e-6);
  const Eigen::Vector2d en_south = UtmFromWgs84(0.0, 9.0, {32, false});
  EXPECT_NEAR(en_south.x(), 500000.0, 1e-6);
  EXPECT_NEAR(en_south.y(), 10000000.0, 1e-6);
}

TEST(UtmFromWgs84, GeographicLibReferencePoint) {
  // GeographicLib's UTMUPS example: 33.3 N, 44.4 E -> 38n 444140.54 3684706.36.
  const UtmZone zone = UtmZoneFor(33.3, 44.4);
  EXPECT_EQ(zone.zone, 38);
  const Eigen::Vector2d en = UtmFromWgs84(33.3, 44.4, zone);
  EXPECT_NEAR(en.x(), 444140.54, 0.01);
  EXPECT_NEAR(en.y(), 3684706.36, 0.01);
  const Eigen::Vector2d ll = Wgs84FromUtm(en, zone);
  EXPECT_NEAR(ll.x(), 33.3, 1e-11);
  EXPECT_NEAR(ll.y(), 44.4, 1e-11);
}

TEST(Wgs84FromUtm, MatchesGdalinfoCornerOfNaipTile) {
  // gdalinfo of naip_20090818.tif (EPSG:26914): Upper Left (485900.000, 5209247.000)
  // (99d11' 8.13"W, 47d 2'11.73"N). NAD83 and WGS84 agree here to well under the
  // 0.01" print precision of gdalinfo for this purpose (null transformation).
  const Eigen::Vector2d ll = Wgs84FromUtm({485900.0, 5209247.0}, {14, true});
  EXPECT_NEAR(ll.x(), Dms(47, 2, 11.73), 0.006 / 3600);
  EXPECT_NEAR(ll.y(), -Dms(99, 11, 8.13), 0.006 / 3600);
}

TEST(UtmFromWgs84, ForcedZoneAcrossEquatorKeepsRequestedHemisphere) {
  const Eigen::Vector2d en = UtmFromWgs84(-0.001, 3.0, {31, true});
  EXPECT_NEAR(en.x(), 500000.0, 1e-3);
  EXPECT_NEAR(en.y(), -110.574 * 0.9996, 0.01);  // 0.001 deg of latitude, times k0
  const Eigen::Vector2d ll = Wgs84FromUtm(en, {31, true});
  EXPECT_NEAR(ll.x(), -0.001, 1e-10);
  // Forced neighbouring zone: still invertible.
  const Eigen::Vector2d en32 = UtmFromWgs84(46.0, 5.9, {32, true});
  const Eigen::Vector2d ll32 = Wgs84FromUtm(en32, {32, true});
  EXPECT_NEAR(ll32.x(), 46.0, 1e-10);
  EXPECT_NEAR(ll32.y(), 5.9, 1e-10);
}

TEST(UtmConvergenceAndScale, LiteralValues) {
  double gamma = 1, k = 0;
  UtmConvergenceAndScale(45.0, 9.0, {32, true}, &gamma, &k);
  EXPECT_NEAR(gamma, 0.0, 1e-12);
  EXPECT_NEAR(k, 0.9996, 1e-12);
  // East of the central meridian in the north, grid north is east of true
  // north: gamma ~ dlon * sin(lat) to first order.
  UtmConvergenceAndScale(45.0, 12.0, {32, true}, &gamma, &k);
  EXPECT_NEAR(gamma, 3.0 * std::sin(M_PI / 4), 0.01);
  EXPECT_GT(gamma, 0.0);
  EXPECT_GT(k, 0.9996);
  // 3 degrees from the central meridian on the equator, k ~ 0.9996 * (1 + x^2/(2R^2)).
  UtmConvergenceAndScale(0.0, 12.0, {32, true}, &gamma, &k);
  EXPECT_NEAR(gamma, 0.0, 1e-12);
  EXPECT_NEAR(k, 1.00097, 2e-5);
}

TEST(LocalEnu, OriginAndRoundTrip) {
  const LocalEnu enu(46.842, -91.994, 190.0);
  EXPECT_LT(enu.EnuFromWgs84(46.842, -91.994, 190.0).norm(), 1e-9);
  for (const Eigen::Vector3d& p :
       {Eigen::Vector3d(1000, 0, 0), Eigen::Vector3d(-250.5, 731.25, 42.0),
        Eigen::Vector3d(3000, -4000, -100)}) {
    const Eigen::Vector3d llh = enu.Wgs84FromEnu(p);
    EXPECT_LT((enu.EnuFromWgs84(llh.x(), llh.y(), llh.z()) - p).norm(), 1e-8);
  }
  // Up is up; north is north; east is east.
  const Eigen::Vector3d up = enu.Wgs84FromEnu({0, 0, 10});
  EXPECT_NEAR(up.x(), 46.842, 1e-12);
  EXPECT_NEAR(up.z(), 200.0, 1e-8);
  EXPECT_GT(enu.Wgs84FromEnu({0, 100, 0}).x(), 46.842);
  EXPECT_GT(enu.Wgs84FromEnu({100, 0, 0}).y(), -91.994);
  // One arc-second of latitude at 46.842 N is ~30.88 m of ground.
  EXPECT_NEAR(enu.EnuFromWgs84(46.842 + 1.0 / 3600, -91.994, 190.0).y(), 30.88, 0.02);
}

TEST(Geocentric, LiteralValues) {
  const Eigen::Vector3d e0 = EcefFromWgs84(0, 0, 0);
  EXPECT_NEAR(e0.x(), 6378137.0, 1e-6);
  EXPECT_NEAR(e0.y(), 0.0, 1e-6);
  EXPECT_NEAR(e0.z(), 0.0, 1e-6);
  const Eigen::Vector3d pole = EcefFromWgs84(90, 0, 0);
  EXPECT_NEAR(pole.z(), 6356752.314245, 1e-6);
  const Eigen::Vector3d east = EcefFromWgs84(0, 90, 100);
  EXPECT_NEAR(east.y(), 6378237.0, 1e-6);
  const Eigen::Vector3d llh = Wgs84FromEcef(EcefFromWgs84(60.4, 22.46, 33.0));
  EXPECT_NEAR(llh.x(), 60.4, 1e-12);
  EXPECT_NEAR(llh.y(), 22.46, 1e-12);
  EXPECT_NEAR(llh.z(), 33.0, 1e-8);
}

TEST(MercatorGroundScale, IsCosLatitude) {
  EXPECT_DOUBLE_EQ(MercatorGroundScale(0.0), 1.0);
  EXPECT_NEAR(MercatorGroundScale(60.0), 0.5, 1e-15);
  // sat_colorado_z18: 0.597 Mercator metres per pixel ~ 0.464 ground metres at 38.98 N.
  EXPECT_NEAR(0.597164283477939 * MercatorGroundScale(38.985), 0.4642, 1e-4);
}

}  // namespace
}  // namespace geoalign
