#pragma once
// A true orthophoto: for every pixel of a nadir view, the surface point
// straight below (ray cast, render/raycaster.h), coloured from the photos
// that see it: projected with each photo's camera model (distortion
// included, core ImgFromCam, COLMAP pixel convention converted at the
// boundary), kept only when an occlusion ray from the point to the camera
// is free, weighted to prefer the most nadir and finest view and feathered
// towards each photo's border so that seams blend. Pixels without surface
// or without a photo get alpha 0 (RGBA output), never a painted colour.

#include <cstdint>
#include <string>
#include <vector>

#include "core/image.h"
#include "core/scene.h"
#include "render/heightfield.h"
#include "render/raycaster.h"
#include "render/view.h"

namespace geoalign {

struct TrueOrthoOptions {
  int max_blend = 3;                  // photos blended per pixel (the best visible ones)
  int max_candidates = 8;             // photos scored per pixel before occlusion tests
  double nadir_power = 4.0;           // weight ~ cos(angle from vertical)^p
  double resolution_power = 2.0;      // weight ~ (photo pixels per model unit)^q
  double feather_px = 60.0;           // weight ramps up over this many photo pixels from the border
  bool occlusion = true;              // occlusion rays towards each camera
  double occlusion_offset_gsd = 1.5;  // occlusion rays start this many GSD off the surface
  int num_threads = 0;                // 0 = all cores
  bool IsValid(std::string* error) const;
};

// A photo with its pose; `image` may be downscaled: image pixels = `scale` x
// camera pixels.
struct TrueOrthoPhoto {
  PosedImage pose;
  ImageU8 image;  // RGB
  double scale = 1.0;
};

struct TrueOrthoReport {
  int64_t num_pixels = 0;
  int64_t num_surface = 0;    // pixels whose ray hit the surface
  int64_t num_with_data = 0;  // of which got colour from at least one photo
  int64_t num_occlusion_rays = 0;
  int64_t num_occluded = 0;
  double mean_blended = 0;  // photos per pixel with data
  double load_s = 0, surface_s = 0, render_s = 0;
  int num_photos = 0;
};

// RGBA. `surface` holds the geometry in the photos' world frame (the view's
// model frame). `best_photo`, when given, receives per pixel the index of
// the photo with the largest weight (-1 = none).
ImageU8 RenderTrueOrtho(const RayCaster& surface, const std::vector<TrueOrthoPhoto>& photos,
                        const NadirView& view, const TrueOrthoOptions& options,
                        TrueOrthoReport* report = nullptr, std::vector<int>* best_photo = nullptr);

// Loads the photos (OpenCV), each area-downscaled so that its resolution on
// the ground at `ground_z` is about `oversample` x the view's. Photos that
// cannot be read throw Error(kBadInput) naming the file.
std::vector<TrueOrthoPhoto> LoadTrueOrthoPhotos(const std::vector<PosedImage>& images,
                                                const NadirView& view, double ground_z,
                                                double oversample = 1.5, int num_threads = 0);

// The whole chain from a levelled reconstruction: height field from the
// points, its mesh in a ray caster, the photos loaded, RenderTrueOrtho.
ImageU8 TrueOrthoFromReconstruction(const PointCloud& leveled_points,
                                    const std::vector<PosedImage>& images, const NadirView& view,
                                    const HeightFieldOptions& surface_options,
                                    const TrueOrthoOptions& options,
                                    TrueOrthoReport* report = nullptr);

}  // namespace geoalign
