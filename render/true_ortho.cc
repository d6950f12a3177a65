#include "render/true_ortho.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <memory>
#include <stdexcept>
#include <vector>

#include "core/camera.h"
#include "core/error.h"
#include "core/parallel.h"
#include "core/timer.h"
#include "render/image_io.h"

namespace geoalign {
namespace {

constexpr int kTile = 16;
constexpr size_t kTilePixels = static_cast<size_t>(kTile) * kTile;
constexpr int kMaxCandidates = 16;

struct PhotoGeometry {
  Eigen::Matrix3d r;
  Eigen::Vector3d t;
  Eigen::Vector3d center;
  double focal;  // mean focal, camera pixels
};

// Bilinear RGB at pixel-convention coordinates (x, y) of an image.
inline void Bilinear(const ImageU8& img, double x, double y, double* rgb) {
  x = std::clamp(x, 0.0, img.width - 1.0);
  y = std::clamp(y, 0.0, img.height - 1.0);
  const int x0 = std::min(static_cast<int>(x), img.width - 2 < 0 ? 0 : img.width - 2);
  const int y0 = std::min(static_cast<int>(y), img.height - 2 < 0 ? 0 : img.height - 2);
  const int x1 = std::min(x0 + 1, img.width - 1), y1 = std::min(y0 + 1, img.height - 1);
  const double fx = x - x0, fy = y - y0;
  const uint8_t* a = img.Pixel(x0, y0);
  const uint8_t* b = img.Pixel(x1, y0);
  const uint8_t* c = img.Pixel(x0, y1);
  const uint8_t* d = img.Pixel(x1, y1);
  for (int k = 0; k < 3; ++k) {
    rgb[k] = (1 - fy) * ((1 - fx) * a[k] + fx * b[k]) + fy * ((1 - fx) * c[k] + fx * d[k]);
  }
}

struct Candidate {
  int photo;
  double weight;
  double x, y;  // camera pixels, project convention
};

struct alignas(64) Counters {
  int64_t surface = 0, data = 0, rays = 0, occluded = 0, blended = 0;
};

struct TileWork;  // TrueOrthoTile's buffers

// Per-thread state of the tile loop.
struct alignas(64) ThreadState {
  Counters counters;
  std::vector<int> tile_photos;  // the photos the current tile can reach
  std::unique_ptr<TileWork> work;
};

// What every pixel reads.
struct OrthoScene {
  const RayCaster& surface;
  const std::vector<TrueOrthoPhoto>& photos;
  std::vector<PhotoGeometry> geo;
  const TrueOrthoOptions& options;
  double occlusion_offset = 0;  // model units
};

// Checks the photos and precomputes their geometry.
std::vector<PhotoGeometry> PhotoGeometries(const std::vector<TrueOrthoPhoto>& photos) {
  std::string error;
  std::vector<PhotoGeometry> geo(photos.size());
  for (size_t i = 0; i < photos.size(); ++i) {
    const PosedImage& p = photos[i].pose;
    if (!p.camera.IsValid(&error)) {
      throw std::invalid_argument("RenderTrueOrtho: photo " + p.name + ": " + error);
    }
    if (photos[i].image.channels != 3 || photos[i].image.empty()) {
      throw std::invalid_argument("RenderTrueOrtho: photo " + p.name + " is not RGB");
    }
    geo[i].r = p.cam_from_world.rotation.toRotationMatrix();
    geo[i].t = p.cam_from_world.translation;
    geo[i].center = -geo[i].r.transpose() * geo[i].t;
    geo[i].focal = 0.5 * (p.camera.FocalX() + p.camera.FocalY());
  }
  return geo;
}

// The surface points under a tile's pixels (ray cast from `z_top`) and their
// bounding box; false when no ray hits.
struct TileSurface {
  std::array<Eigen::Vector3d, kTilePixels> position;
  std::array<bool, kTilePixels> hit;
  Eigen::Vector3d lo, hi;
};
bool CastTile(const RayCaster& surface, const NadirView& view, int x0, int y0, int tw, int th,
              double z_top, TileSurface* ts, Counters* cnt) {
  ts->lo = Eigen::Vector3d::Constant(1e300);
  ts->hi = -ts->lo;
  std::array<Ray, kTilePixels> rays;
  std::array<float, kTilePixels> distance;
  for (int y = 0; y < th; ++y) {
    for (int x = 0; x < tw; ++x) {
      const Eigen::Vector2d xy = view.ModelFromPixel(Eigen::Vector2d(x0 + x, y0 + y));
      Ray& ray = rays[y * tw + x];
      ray.origin = Eigen::Vector3d(xy.x(), xy.y(), z_top);
      ray.direction = Eigen::Vector3d(0, 0, -1);
    }
  }
  surface.HitDistances(rays.data(), tw * th, distance.data());
  for (int y = 0; y < th; ++y) {
    for (int x = 0; x < tw; ++x) {
      const int k = y * kTile + x;
      const float d = distance[y * tw + x];
      ts->hit[k] = std::isfinite(d);
      if (!ts->hit[k]) continue;
      ts->position[k] = rays[y * tw + x].At(d);
      ts->lo = ts->lo.cwiseMin(ts->position[k]);
      ts->hi = ts->hi.cwiseMax(ts->position[k]);
      ++cnt->surface;
    }
  }
  return (ts->lo.array() <= ts->hi.array()).all();
}

// The photos whose image the box [lo, hi] can reach (pinhole part only: a
// cheap, slightly generous bound), into `cand`; returns how many.
int PhotosReachingBox(const OrthoScene& scene, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi,
                      std::vector<int>* cand) {
  int ncand = 0;
  for (int i = 0; i < static_cast<int>(scene.photos.size()); ++i) {
    const Camera& cam = scene.photos[i].pose.camera;
    const PhotoGeometry& g = scene.geo[i];
    double umin = 1e300, umax = -1e300, vmin = 1e300, vmax = -1e300;
    bool front = false;
    for (int corner = 0; corner < 8; ++corner) {
      const Eigen::Vector3d p((corner & 1) ? hi.x() : lo.x(), (corner & 2) ? hi.y() : lo.y(),
                              (corner & 4) ? hi.z() : lo.z());
      const Eigen::Vector3d pc = g.r * p + g.t;
      if (pc.z() <= 0) continue;
      front = true;
      const double u = cam.FocalX() * pc.x() / pc.z() + cam.PrincipalX();
      const double v = cam.FocalY() * pc.y() / pc.z() + cam.PrincipalY();
      umin = std::min(umin, u);
      umax = std::max(umax, u);
      vmin = std::min(vmin, v);
      vmax = std::max(vmax, v);
    }
    const double mx = 0.1 * cam.width, my = 0.1 * cam.height;
    if (!front || umax < -mx || vmax < -my || umin > cam.width + mx || vmin > cam.height + my) {
      continue;
    }
    (*cand)[ncand++] = i;
  }
  return ncand;
}

// x^p for the weights' powers: the default ones (4 and 2) and other small
// integers by multiplication; std::pow, the general case, was 11% of the
// demo's true orthophoto.
double WeightPow(double x, double p) {
  if (p == 2.0) return x * x;
  if (p == 4.0) return (x * x) * (x * x);
  if (p == 1.0) return x;
  if (p == 0.0) return 1.0;
  if (p == 3.0) return x * x * x;
  return std::pow(x, p);
}

// Scores every candidate photo that sees p inside its image and keeps the
// best `max_candidates` in `best`, by descending weight; returns how many.
int BestCandidates(const OrthoScene& scene, const Eigen::Vector3d& p, const int* cand, int ncand,
                   std::array<Candidate, kMaxCandidates>* best) {
  const TrueOrthoOptions& options = scene.options;
  int nbest = 0;
  for (int c = 0; c < ncand; ++c) {
    const int i = cand[c];
    const Camera& cam = scene.photos[i].pose.camera;
    const PhotoGeometry& g = scene.geo[i];
    const Eigen::Vector3d pc = g.r * p + g.t;
    if (pc.z() <= 0) continue;
    const Eigen::Vector2d px = PixelFromColmap(ImgFromCam(cam, pc));
    if (!px.allFinite()) continue;
    const double border = std::min(std::min(px.x(), px.y()),
                                   std::min(cam.width - 1 - px.x(), cam.height - 1 - px.y()));
    if (border <= 0) continue;
    const Eigen::Vector3d to_cam = g.center - p;
    const double dist = to_cam.norm();
    const double cos_nadir = to_cam.z() / dist;
    if (cos_nadir <= 0.05) continue;
    const double f = std::min(1.0, border / options.feather_px);
    const double feather = f * f * (3 - 2 * f);
    const double res = g.focal / pc.z();
    const double w = feather * WeightPow(cos_nadir, options.nadir_power) *
                     WeightPow(res, options.resolution_power);
    if (!(w > 0)) continue;
    Candidate cd{i, w, px.x(), px.y()};
    if (nbest < options.max_candidates) {
      (*best)[nbest++] = cd;
    } else if (w > (*best)[nbest - 1].weight) {
      (*best)[nbest - 1] = cd;
    } else {
      continue;
    }
    for (int j = nbest - 1; j > 0 && (*best)[j].weight > (*best)[j - 1].weight; --j) {
      std::swap((*best)[j], (*best)[j - 1]);
    }
  }
  return nbest;
}

// One pixel of a tile being composited: its candidates, the next to test,
// and the blend so far.
struct PixelBlend {
  std::array<Candidate, kMaxCandidates> best;
  std::array<bool, kMaxCandidates> blocked;  // the occlusion ray's answer, once tested
  int nbest = 0, next = 0, used = 0, top = -1;
  double sum[3] = {0, 0, 0}, wsum = 0;
};

// Per-thread buffers of TrueOrthoTile.
struct TileWork {
  std::array<PixelBlend, kTilePixels> pixels;
  std::vector<Ray> rays;
  std::vector<int> owner;  // pixel x kMaxCandidates + candidate of each ray
  // A round's answers: at most max_blend (<= kMaxCandidates) rays a pixel.
  std::array<bool, kTilePixels * kMaxCandidates> occluded;
};

void BlendCandidate(const OrthoScene& scene, const Candidate& cd, PixelBlend* px) {
  const TrueOrthoPhoto& ph = scene.photos[cd.photo];
  double rgb[3];
  // Camera pixels to the (downscaled) image: scale COLMAP coordinates.
  Bilinear(ph.image, (cd.x + 0.5) * ph.scale - 0.5, (cd.y + 0.5) * ph.scale - 0.5, rgb);
  for (int ch = 0; ch < 3; ++ch) px->sum[ch] += cd.weight * rgb[ch];
  px->wsum += cd.weight;
  if (px->top < 0) px->top = cd.photo;
  ++px->used;
}

// The tile's pixels over their surface points (each a pure function of the
// scene and its point): the weighted blend of the best `max_blend` candidates
// whose occlusion ray is free, into rgba (alpha 255), the photo of the
// largest weight into top[k] (-1, rgba untouched, when no photo gives
// colour). The candidates are tested in order, as one pixel at a time would;
// the rays of all the tile's pixels go to Embree together, in rounds: first
// each pixel's best max_blend, then for the pixels that lost some to
// occlusion the next ones.
void TrueOrthoTile(const OrthoScene& scene, const TileSurface& ts, int tw, int th, const int* cand,
                   int ncand, TileWork* work, ImageU8* out, int x0, int y0, int* top,
                   Counters* cnt) {
  const TrueOrthoOptions& options = scene.options;
  auto& pixels = work->pixels;
  for (int k = 0; k < static_cast<int>(kTilePixels); ++k) {
    PixelBlend& px = pixels[k];
    px = PixelBlend();
    if (k % kTile < tw && k / kTile < th && ts.hit[k])
      px.nbest = BestCandidates(scene, ts.position[k], cand, ncand, &px.best);
  }
  if (!options.occlusion) {
    for (size_t k = 0; k < kTilePixels; ++k) {
      PixelBlend& px = pixels[k];
      for (; px.next < px.nbest && px.used < options.max_blend; ++px.next)
        BlendCandidate(scene, px.best[px.next], &px);
    }
  } else {
    for (;;) {
      // Rank by rank: neighbouring pixels' rays of one rank mostly go to one
      // photo, which Embree's packets like.
      work->rays.clear();
      work->owner.clear();
      for (int rank = 0; rank < options.max_blend; ++rank) {
        for (int k = 0; k < static_cast<int>(kTilePixels); ++k) {
          const PixelBlend& px = pixels[k];
          const int j = px.next + rank;
          if (rank >= options.max_blend - px.used || j >= px.nbest) continue;
          const Eigen::Vector3d& p = ts.position[k];
          const Eigen::Vector3d to_cam = scene.geo[px.best[j].photo].center - p;
          const double dist = to_cam.norm();
          Ray ray;
          ray.origin = p;
          ray.direction = to_cam / dist;
          ray.t_near = scene.occlusion_offset;
          ray.t_far = dist;
          work->rays.push_back(ray);
          work->owner.push_back(k * kMaxCandidates + j);
        }
      }
      const size_t n = work->rays.size();
      if (n == 0) break;
      scene.surface.OccludedMany(work->rays.data(), static_cast<int>(n), work->occluded.data());
      cnt->rays += static_cast<int64_t>(n);
      for (size_t r = 0; r < n; ++r) {
        const int k = work->owner[r] / kMaxCandidates, j = work->owner[r] % kMaxCandidates;
        pixels[k].blocked[j] = work->occluded[r];
        cnt->occluded += work->occluded[r];
      }
      // Each pixel's tested candidates in order, as one pixel at a time would.
      for (PixelBlend& px : pixels) {
        const int stop = std::min(px.nbest, px.next + options.max_blend - px.used);
        for (; px.next < stop; ++px.next) {
          if (!px.blocked[px.next]) BlendCandidate(scene, px.best[px.next], &px);
        }
      }
    }
  }
  for (int y = 0; y < th; ++y) {
    for (int x = 0; x < tw; ++x) {
      const int k = y * kTile + x;
      const PixelBlend& px = pixels[k];
      top[k] = px.top;
      if (px.used == 0) continue;
      uint8_t* rgba = out->Pixel(x0 + x, y0 + y);
      for (int ch = 0; ch < 3; ++ch) {
        rgba[ch] = static_cast<uint8_t>(std::clamp(std::lround(px.sum[ch] / px.wsum), 0L, 255L));
      }
      rgba[3] = 255;
      ++cnt->data;
      cnt->blended += px.used;
    }
  }
}

void FillReport(const std::vector<ThreadState>& states, int64_t num_pixels, int num_photos,
                TrueOrthoReport* report) {
  report->num_pixels = num_pixels;
  report->num_surface = report->num_with_data = report->num_occlusion_rays = report->num_occluded =
      0;
  int64_t blended = 0;
  for (const ThreadState& s : states) {
    const Counters& c = s.counters;
    report->num_surface += c.surface;
    report->num_with_data += c.data;
    report->num_occlusion_rays += c.rays;
    report->num_occluded += c.occluded;
    blended += c.blended;
  }
  report->mean_blended =
      report->num_with_data ? static_cast<double>(blended) / report->num_with_data : 0.0;
  report->num_photos = num_photos;
}

}  // namespace

bool TrueOrthoOptions::IsValid(std::string* error) const {
  if (max_blend < 1 || max_blend > kMaxCandidates) return *error = "max_blend must be 1..16", false;
  if (max_candidates < max_blend || max_candidates > kMaxCandidates) {
    return *error = "max_candidates must be max_blend..16", false;
  }
  if (!(nadir_power >= 0) || !(resolution_power >= 0)) return *error = "powers must be >= 0", false;
  if (!(feather_px > 0)) return *error = "feather_px must be > 0", false;
  if (!(occlusion_offset_gsd >= 0)) return *error = "occlusion_offset_gsd must be >= 0", false;
  return true;
}

ImageU8 RenderTrueOrtho(const RayCaster& surface, const std::vector<TrueOrthoPhoto>& photos,
                        const NadirView& view, const TrueOrthoOptions& options,
                        TrueOrthoReport* report, std::vector<int>* best_photo) {
  const Stopwatch watch;
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument("RenderTrueOrtho: " + error);
  if (!view.IsValid(&error)) throw std::invalid_argument("RenderTrueOrtho: " + error);
  const int np = static_cast<int>(photos.size());
  const OrthoScene scene{surface, photos, PhotoGeometries(photos), options,
                         options.occlusion_offset_gsd * view.gsd};
  const int width = view.width, height = view.height;
  ImageU8 out(width, height, 4, 0);
  if (best_photo) best_photo->assign(static_cast<size_t>(width) * height, -1);
  const double z_top = surface.BoundsMax().z() + 1.0 + 1e-3 * std::abs(surface.BoundsMax().z());
  const int ntx = (width + kTile - 1) / kTile, nty = (height + kTile - 1) / kTile;
  std::vector<ThreadState> states(EffectiveNumThreads(options.num_threads));
  for (ThreadState& s : states) {
    s.tile_photos.resize(np);
    s.work = std::make_unique<TileWork>();
  }

  ParallelFor(
      0, static_cast<int64_t>(ntx) * nty,
      [&](int64_t tile, int thread) {
        ThreadState& state = states[thread];
        const int x0 = static_cast<int>(tile % ntx) * kTile,
                  y0 = static_cast<int>(tile / ntx) * kTile;
        const int tw = std::min(kTile, width - x0), th = std::min(kTile, height - y0);
        TileSurface ts;
        if (!CastTile(surface, view, x0, y0, tw, th, z_top, &ts, &state.counters)) return;
        const int ncand = PhotosReachingBox(scene, ts.lo, ts.hi, &state.tile_photos);
        std::array<int, kTilePixels> top;
        TrueOrthoTile(scene, ts, tw, th, state.tile_photos.data(), ncand, state.work.get(), &out,
                      x0, y0, top.data(), &state.counters);
        if (best_photo) {
          for (int y = 0; y < th; ++y) {
            for (int x = 0; x < tw; ++x) {
              const int t = top[y * kTile + x];
              if (t >= 0) (*best_photo)[static_cast<size_t>(y0 + y) * width + x0 + x] = t;
            }
          }
        }
      },
      options.num_threads, 2);

  if (report) {
    FillReport(states, static_cast<int64_t>(width) * height, np, report);
    report->render_s = watch.Seconds();
  }
  return out;
}

std::vector<TrueOrthoPhoto> LoadTrueOrthoPhotos(const std::vector<PosedImage>& images,
                                                const NadirView& view, double ground_z,
                                                double oversample, int num_threads) {
  std::vector<TrueOrthoPhoto> photos(images.size());
  ParallelFor(
      0, static_cast<int64_t>(images.size()),
      [&](int64_t i, int) {
        const PosedImage& p = images[i];
        const Eigen::Vector3d c = -(p.cam_from_world.rotation.toRotationMatrix().transpose() *
                                    p.cam_from_world.translation);
        const double h = std::max(1e-9, c.z() - ground_z);
        const double f = 0.5 * (p.camera.FocalX() + p.camera.FocalY());
        // Photo pixels per model unit on the ground ~ f / h; the view needs 1 / gsd.
        const double scale = std::min(1.0, oversample * h / (f * view.gsd));
        TrueOrthoPhoto& ph = photos[i];
        ph.pose = p;
        ph.image = ReadPhotoScaled(p.path, scale);
        ph.scale = static_cast<double>(ph.image.width) / std::max(1, p.camera.width);
      },
      num_threads);
  return photos;
}

ImageU8 TrueOrthoFromReconstruction(const PointCloud& leveled_points,
                                    const std::vector<PosedImage>& images, const NadirView& view,
                                    const HeightFieldOptions& surface_options,
                                    const TrueOrthoOptions& options, TrueOrthoReport* report) {
  Stopwatch watch;
  const HeightField field = BuildHeightField(leveled_points, view, surface_options);
  const TriangleMesh mesh = MeshFromHeightField(field);
  if (mesh.faces.empty()) throw NoAnswer("true ortho: no surface under the view (no points)");
  RayCaster caster;
  caster.AddMesh(mesh);
  caster.Commit();
  // Ground height for the photo scale: the field's median.
  std::vector<float> zs;
  for (size_t k = 0; k < field.z.size(); ++k) {
    if (field.valid[k]) zs.push_back(field.z[k]);
  }
  std::nth_element(zs.begin(), zs.begin() + zs.size() / 2, zs.end());
  const double surface_s = watch.Seconds();
  watch.Restart();
  const std::vector<TrueOrthoPhoto> photos =
      LoadTrueOrthoPhotos(images, view, zs[zs.size() / 2], 1.5, options.num_threads);
  const double load_s = watch.Seconds();
  TrueOrthoReport rep;
  ImageU8 out = RenderTrueOrtho(caster, photos, view, options, &rep);
  rep.surface_s = surface_s;
  rep.load_s = load_s;
  if (report) *report = rep;
  return out;
}

}  // namespace geoalign
