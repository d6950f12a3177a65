#include "synth/photo.h"

#include <algorithm>
#include <cmath>
#include <random>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "render/image_io.h"
#include "synth/noise.h"

namespace geoalign {
namespace {

cv::Mat MatFromImage(const ImageU8& image) {
  cv::Mat rgb(image.height, image.width, CV_8UC(image.channels),
              const_cast<uint8_t*>(image.data.data()));
  return rgb.clone();
}

ImageU8 ImageFromMat(const cv::Mat& mat) {
  ImageU8 image(mat.cols, mat.rows, mat.channels());
  cv::Mat view(mat.rows, mat.cols, mat.type(), image.data.data());
  mat.copyTo(view);
  return image;
}

}  // namespace

bool PhotoRenderOptions::IsValid(std::string* error) const {
  if (samples_per_axis < 1 || samples_per_axis > 8) {
    if (error) *error = "photo samples per axis must be in 1..8";
    return false;
  }
  if (vignetting < 0 || vignetting > 0.9 || noise_sigma < 0 || noise_sigma > 50) {
    if (error) *error = "vignetting must be in [0, 0.9] and noise in [0, 50]";
    return false;
  }
  return true;
}

bool SatelliteRenderOptions::IsValid(std::string* error) const {
  if (!view.IsValid(error)) return false;
  if (!(off_nadir_deg >= 0 && off_nadir_deg < 45)) {
    if (error) *error = "satellite off-nadir angle must be in [0, 45) degrees";
    return false;
  }
  if (jpeg_quality < 0 || jpeg_quality > 100 || blur_sigma_px < 0 || blur_sigma_px > 10) {
    if (error) *error = "satellite JPEG quality must be in 0..100 and blur in [0, 10] px";
    return false;
  }
  return true;
}

namespace {

// The unit vector towards the sun (x East, y North, z Up) from its azimuth
// (clockwise from North) and elevation, in radians.
Eigen::Vector3d SunDirection(double azimuth_rad, double elevation_rad) {
  return Eigen::Vector3d(std::sin(azimuth_rad) * std::cos(elevation_rad),
                         std::cos(azimuth_rad) * std::cos(elevation_rad), std::sin(elevation_rad));
}

}  // namespace

SynthAppearance SurveyDayLook(uint64_t seed) {
  SynthAppearance look;
  const double az = RadFromDeg(120 + 60 * HashUnit(HashU64(seed ^ 0x5A11)));
  const double el = RadFromDeg(45 + 15 * HashUnit(HashU64(seed ^ 0x5A12)));
  look.sun_direction = SunDirection(az, el);
  look.sun_intensity = 0.8f;
  look.ambient = 0.35f;
  look.season = 0.0f;
  return look;
}

SynthAppearance SatelliteDayLook(uint64_t seed) {
  SynthAppearance look;
  const double az = RadFromDeg(190 + 40 * HashUnit(HashU64(seed ^ 0x5B11)));
  const double el = RadFromDeg(28 + 12 * HashUnit(HashU64(seed ^ 0x5B12)));
  look.sun_direction = SunDirection(az, el);
  look.sun_intensity = 0.7f;
  look.ambient = 0.42f;
  look.season = 0.55f;                               // drier vegetation
  look.tint = Eigen::Vector3f(1.06f, 0.98f, 0.86f);  // warmer, hazier colour
  look.exposure = 0.95f;
  return look;
}

ImageU8 RenderSynthPhoto(const SynthWorld& world, const RayCaster& caster, const Camera& camera,
                         const Rigid3& cam_from_world, const SynthAppearance& look,
                         const PhotoRenderOptions& options, uint64_t seed) {
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument("PhotoRenderOptions: " + error);
  RenderOptions render;
  render.samples_per_axis = options.samples_per_axis;
  render.num_threads = options.num_threads;
  ImageU8 image = RenderImage(
      caster, camera.width, camera.height, PinholeRays(camera, cam_from_world),
      [&](const Ray& ray, const RayHit& hit, int) { return world.Shade(caster, ray, hit, look); },
      render);
  // Vignetting and sensor noise (deterministic per photo).
  const double cx = camera.width / 2.0, cy = camera.height / 2.0;
  const double r_max2 = cx * cx + cy * cy;
  const uint64_t noise_seed = HashU64(seed ^ 0x401531ull);
  for (int y = 0; y < camera.height; ++y) {
    for (int x = 0; x < camera.width; ++x) {
      const double r2 = ((x - cx) * (x - cx) + (y - cy) * (y - cy)) / r_max2;
      const double gain = 1.0 - options.vignetting * r2;
      uint8_t* p = image.Pixel(x, y);
      // A cheap approximately Gaussian noise: sum of three uniforms.
      const uint64_t h = HashCombine(noise_seed, static_cast<uint64_t>(y) * camera.width + x);
      const double u =
          (HashUnit(h) + HashUnit(h >> 7 | h << 57) + HashUnit(HashU64(h)) - 1.5) * 2.0;
      const double n = options.noise_sigma * u;
      for (int c = 0; c < 3; ++c)
        p[c] = static_cast<uint8_t>(std::clamp(std::lround(p[c] * gain + n), 0L, 255L));
    }
  }
  return image;
}

ImageU8 RenderSynthSatellite(const SynthWorld& world, const RayCaster& caster,
                             const std::vector<SynthBuilding>& buildings,
                             const SatelliteRenderOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument("SatelliteRenderOptions: " + error);
  OrthoView view = options.view;
  const double off = RadFromDeg(options.off_nadir_deg),
               az = RadFromDeg(options.off_nadir_azimuth_deg);
  // Rays travel from the satellite (at bearing az, elevation 90 - off) to the ground.
  view.direction =
      -Eigen::Vector3d(std::sin(az) * std::sin(off), std::cos(az) * std::sin(off), std::cos(off));
  view.aim_z = [&world](double x, double y) { return world.TerrainHeight(x, y); };
  view.z_top = caster.BoundsMax().z() + 10.0;
  RenderOptions render;
  render.samples_per_axis = options.samples_per_axis;
  render.num_threads = options.num_threads;
  ImageU8 image = RenderImage(
      caster, view.width, view.height, OrthoRays(view),
      [&](const Ray& ray, const RayHit& hit, int) {
        return world.Shade(caster, ray, hit, options.look, &buildings);
      },
      render);
  cv::Mat mat = MatFromImage(image);
  if (options.blur_sigma_px > 0) cv::GaussianBlur(mat, mat, cv::Size(0, 0), options.blur_sigma_px);
  if (options.jpeg_quality > 0) {
    std::vector<uchar> bytes;
    cv::imencode(".jpg", mat, bytes, {cv::IMWRITE_JPEG_QUALITY, options.jpeg_quality});
    mat = cv::imdecode(bytes, cv::IMREAD_UNCHANGED);
  }
  return ImageFromMat(mat);
}

void WriteImageFile(const std::string& path, const ImageU8& image, int jpeg_quality) {
  if (image.empty() || (image.channels != 1 && image.channels != 3)) {
    throw std::invalid_argument("WriteImageFile: need a 1- or 3-channel image");
  }
  WriteImageAtomic(path, image, jpeg_quality);
}

ImageU8 ReadImageFile(const std::string& path) {
  cv::Mat mat = cv::imread(path, cv::IMREAD_COLOR);
  if (mat.empty()) throw BadInput(path, "cannot read image");
  cv::cvtColor(mat, mat, cv::COLOR_BGR2RGB);
  return ImageFromMat(mat);
}

}  // namespace geoalign
