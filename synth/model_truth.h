#pragma once
// How a reconstruction of a generated survey departs from its truth
// (truth.json): the model's camera centres fitted to the true ones, its points
// to the same points triangulated with the true cameras (poses and lens), each
// by the best similarity. Their scales' ratio is the error of the cameras'
// spread over the ground (reconstruct/distortion.h), which a registration of
// the ground cannot see. For benches and tests.

#include "core/json_io.h"
#include "reconstruct/colmap_model.h"

namespace geoalign {

struct ModelAgainstTruth {
  int num_cameras = 0;
  int num_points = 0;       // with three or more observations
  double camera_scale = 0;  // truth metres per model unit, from the cameras
  double point_scale = 0;   // the same from the points
  double camera_rms_m = 0;  // residuals after each fit
  double point_rms_m = 0;
  // The model's cameras spread over its ground, minus one (point_scale /
  // camera_scale - 1): > 0 when they sit too far out.
  double spread_error_rel = 0;
};

// Throws BadInput (naming "truth.json") for a malformed truth, or fewer than
// three cameras or points to fit.
ModelAgainstTruth CompareModelWithTruth(const ColmapModel& model, const Json& truth);

}  // namespace geoalign
