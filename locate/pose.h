#pragma once
// The camera pose of a registered stabilised view (locate/locate.h step 5).
//
// On the ground: the view's nadir point (its principal point; the virtual
// camera looks straight down) lands where satellite_from_query puts it; the
// camera is above that point, at the height the registered scale implies
// (ground metres per view pixel x the view's focal length in pixels) over
// the ground there (the DEM, else the ground plane). Its yaw is the compass
// bearing of the view's up direction on the satellite.
//
// sigma_m (1-sigma, horizontal): the registration's centre uncertainty
// (RegistrationSigmaM), the attitude's, height x tan(attitude sigma), and the
// raster's own error, added in quadrature.

#include "georef/dem.h"
#include "georef/raster.h"
#include "locate/locate.h"
#include "locate/options.h"
#include "locate/stabilised_view.h"

namespace geoalign {

// Fills out's fix fields (lat, lon, alt_m, yaw, pitch, roll, sigma, prior
// shift) from out->registration (which must be ok) and sets status "ok", or
// "rejected" with the reason when the fix lies outside its prior window.
void SolveFixOnGround(const StabilisedView& view, const GeoRaster& satellite, const DemRaster* dem,
                      const LocateOptions& options, LocatedPhoto* out);

// Spatial resection (OpenCV solvePnPRansac, then Levenberg-Marquardt on the
// inliers): the registration's inliers lifted to 3D (the satellite point on
// the DEM or the ground plane) against their rays in the real camera; the
// camera centre, yaw, pitch and roll replace the ground-plane fix when the
// resection is consistent with it (enough inliers, within a few metres),
// and sigma_m becomes the resection covariance's (largest horizontal axis)
// plus the registration's. Returns false, leaving `out` unchanged, when it is
// not (too few points, no solution, or a solution far from the ground fix).
bool RefineByResection(const StabilisedView& view, const GeoRaster& satellite, const DemRaster* dem,
                       const LocateOptions& options, LocatedPhoto* out);

// The registration's 1-sigma uncertainty of where the view's centre lands,
// in ground metres: REG.json's `uncertainty.center_sigma_px` (the Ceres
// covariance of the fit) when it is valid, else residual_px /
// sqrt(num_inliers); x the satellite's ground gsd. `how` (may be null) says which.
double RegistrationSigmaM(const RegistrationReport& reg, double satellite_gsd_m, std::string* how);

// Compass bearing (degrees, [0, 360)) from `from` to `to` on the local plane.
double BearingDeg(const LatLon& from, const LatLon& to);
// Horizontal distance in metres on the local plane (short distances).
double DistanceM(const LatLon& a, const LatLon& b);

}  // namespace geoalign
