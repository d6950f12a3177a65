#pragma once
// Track-level consistency of a sequence's fixes (locate/locate.h): a robust
// smoother over the capture-time track, and the fixes it finds inconsistent
// with their neighbours flagged (status "rejected" with the reason), never
// moved.
//
// The smoother (Ceres): one 2D position per trusted fix with a capture time,
// in a local East/North frame; each pulled towards its fix, (p - fix) /
// sigma_m under a Huber loss (so one wrong fix cannot drag the track), and a
// constant-velocity prior on each three consecutive positions, the change of
// velocity over the mean interval, / accel_sigma, squared (a robust prior
// would follow a lone wrong fix: its bump costs less than the fix's pull). A
// turn at the end of a line bends the track a few metres, under the floor:
// a fix further from the smoothed track than max(flag_sigmas x sigma_m,
// flag_min_m) is flagged
// (LocateOptions::smoothing).

#include "locate/locate.h"

namespace geoalign {

struct TrackSmoothingReport {
  int num_checked = 0;  // fixes the smoother used
  int num_flagged = 0;
};

// Checks the "ok" photos of `report` that have a capture time, in capture
// order; sets their track_residual_m, flags the inconsistent ones (status
// "rejected", reason naming the distance) and recounts num_ok / num_rejected.
TrackSmoothingReport SmoothTrack(const TrackSmoothingOptions& options, LocateReport* report);

}  // namespace geoalign
