#pragma once
// Photos and the satellite image of the synthetic world, and their JPEG I/O
// (OpenCV). Pixels follow the project's convention; images are RGB.

#include <cstdint>
#include <string>
#include <vector>

#include "core/camera.h"
#include "core/image.h"
#include "core/transforms.h"
#include "render/raycaster.h"
#include "synth/world.h"

namespace geoalign {

struct PhotoRenderOptions {
  int samples_per_axis = 2;  // supersampling (n x n per pixel)
  double vignetting = 0.12;  // brightness loss at the image corners
  double noise_sigma = 1.5;  // sensor noise, grey levels
  int num_threads = 0;
  bool IsValid(std::string* error) const;
};

// A drone photo: the world lit by `look` (sun + ambient, shadows) through a
// core Camera at cam_from_world (world frame).
ImageU8 RenderSynthPhoto(const SynthWorld& world, const RayCaster& caster, const Camera& camera,
                         const Rigid3& cam_from_world, const SynthAppearance& look,
                         const PhotoRenderOptions& options, uint64_t seed);

// The satellite image "of another day": an orthographic view slightly off
// nadir (orthorectified to the terrain, so buildings lean), another sun and
// colour, blur, and JPEG noise. `buildings` are that day's buildings and
// `caster` must hold them (SynthWorld::BuildCaster(&buildings)).
struct SatelliteRenderOptions {
  OrthoView view;  // extent and GSD (direction is set from off_nadir)
  double off_nadir_deg = 4.0;
  double off_nadir_azimuth_deg = 250.0;  // bearing of the satellite seen from the ground
  SynthAppearance look;                  // another day's light and colour
  double blur_sigma_px = 0.7;
  int jpeg_quality = 45;  // 0 = no JPEG round trip
  int samples_per_axis = 2;
  int num_threads = 0;
  bool IsValid(std::string* error) const;
};
ImageU8 RenderSynthSatellite(const SynthWorld& world, const RayCaster& caster,
                             const std::vector<SynthBuilding>& buildings,
                             const SatelliteRenderOptions& options);

// The appearance of the survey day and of the satellite's day, from a seed.
SynthAppearance SurveyDayLook(uint64_t seed);
SynthAppearance SatelliteDayLook(uint64_t seed);

// JPEG/PNG through OpenCV (format from the extension). WriteImageFile writes
// exactly `path` (callers wanting atomicity pass an AtomicOutput temp path);
// throws Error(kBadInput) naming the file on failure.
void WriteImageFile(const std::string& path, const ImageU8& image, int jpeg_quality = 92);
// RGB (3 channels); throws BadInput naming the file when unreadable.
ImageU8 ReadImageFile(const std::string& path);

}  // namespace geoalign
