#pragma once
// A synthetic georeferencing problem with known truth, for the georef tests:
// a Web Mercator satellite raster, a true enu_from_leveled at a known ENU
// origin, a tilted/scaled SfM model frame, cameras, and the level.json /
// nadir.json / REG.json chain generated from the truth.

#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "core/json_io.h"
#include "core/nadir_view.h"
#include "core/scene.h"
#include "core/umeyama.h"
#include "georef/apply.h"
#include "georef/geodesy.h"
#include "georef/georef.h"
#include "georef/raster.h"

namespace geoalign {
namespace testing_georef {

struct SyntheticGeoref {
  std::filesystem::path dir;
  // Truth.
  double lat0 = 38.985, lon0 = -107.886, h0 = 2500.0;  // ENU origin on the ground
  Sim3 enu_from_leveled;
  Sim3 leveled_from_model;
  std::vector<Eigen::Vector3d> camera_centers_enu;
  std::vector<double> camera_yaw_deg;
  std::vector<PosedImage> images_in_model;
  NadirView nadir;
  // Files.
  std::string satellite_tif, level_json, nadir_json, register_json;

  LocalEnu TrueEnu() const { return LocalEnu(lat0, lon0, h0); }
  Eigen::Vector3d TrueWgs84FromLeveled(const Eigen::Vector3d& leveled) const {
    return TrueEnu().Wgs84FromEnu(enu_from_leveled * leveled);
  }
};

inline Eigen::Vector2d MercatorFromWgs84(double lat, double lon) {
  const double r = 6378137.0;
  return {r * lon * M_PI / 180, r * std::log(std::tan(M_PI / 4 + lat * M_PI / 360))};
}

// cam_from_enu for a camera at `center` whose image top faces bearing
// `yaw_deg`, tilted `tilt_deg` from nadir towards that bearing.
inline Rigid3 CamFromEnu(const Eigen::Vector3d& center, double yaw_deg, double tilt_deg) {
  const double b = yaw_deg * M_PI / 180;
  const Eigen::Vector3d heading(std::sin(b), std::cos(b), 0);
  const Eigen::Vector3d z0(0, 0, -1), y0 = -heading;  // nadir: forward down, image down = -heading
  const Eigen::Vector3d x0 = y0.cross(z0);
  // Tilt about the camera's x axis so that the forward direction leans towards the heading.
  const Eigen::AngleAxisd tilt(tilt_deg * M_PI / 180, x0);
  Eigen::Matrix3d enu_from_cam;
  enu_from_cam.col(0) = x0;
  enu_from_cam.col(1) = tilt * y0;
  enu_from_cam.col(2) = tilt * z0;
  const Eigen::Matrix3d r = enu_from_cam.transpose();
  return Rigid3(Eigen::Quaterniond(r), -(r * center));
}

inline SyntheticGeoref MakeSyntheticGeoref(const std::filesystem::path& dir) {
  SyntheticGeoref s;
  s.dir = dir;
  std::filesystem::create_directories(dir);
  // Satellite: EPSG:3857, 0.6 Mercator m per pixel, centred near the site.
  const Eigen::Vector2d m0 = MercatorFromWgs84(s.lat0, s.lon0);
  const double px = 0.6;
  const GeoTransform gt = {m0.x() - 300 * px, px, 0, m0.y() + 260 * px, 0, -px};
  s.satellite_tif = (dir / "satellite.tif").string();
  WriteGeoTiff(s.satellite_tif, ImageU8(64, 64, 3, 90), gt, "EPSG:3857");

  // Truth: leveled -> ENU (2.5 m per unit, rotated 35 degrees), model -> leveled (tilted).
  s.enu_from_leveled =
      Sim3(2.5, Eigen::Quaterniond(Eigen::AngleAxisd(35 * M_PI / 180, Eigen::Vector3d::UnitZ())),
           Eigen::Vector3d(12.0, -7.0, 0.0));
  s.leveled_from_model =
      Sim3(0.8, Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 0.5).normalized())),
           Eigen::Vector3d(1, 2, 3));
  const Sim3 model_from_enu = (s.enu_from_leveled * s.leveled_from_model).Inverse();

  // Cameras: a 3x3 grid 40-60 m up, nadir with various yaws, one oblique.
  int idx = 0;
  for (int a = -1; a <= 1; ++a) {
    for (int b = -1; b <= 1; ++b, ++idx) {
      const Eigen::Vector3d c(40.0 * a + 3, 30.0 * b - 2, 40.0 + 5 * (a + 1) + 2.5 * b);
      const double yaw = std::fmod(20.0 + 37.0 * idx, 360.0);
      const double tilt = (idx == 4) ? 40.0 : 0.0;
      PosedImage im;
      im.name = "IMG_" + std::to_string(idx) + ".JPG";
      im.camera.params = {1000, 500, 400};
      im.camera.width = 1000;
      im.camera.height = 800;
      im.cam_from_world = CamFromEnu(c, yaw, tilt);
      TransformPosedImage(model_from_enu, &im);
      s.camera_centers_enu.push_back(c);
      s.camera_yaw_deg.push_back(yaw);
      s.images_in_model.push_back(im);
    }
  }

  // level.json.
  Json level;
  level["leveled_from_model"] = JsonFromMatrix(s.leveled_from_model.ToMatrix4());
  s.level_json = (dir / "level.json").string();
  WriteJsonFileAtomic(s.level_json, level);

  // nadir.json: a 320x240 render at 0.2 leveled units (0.5 m) per pixel.
  NadirView& v = s.nadir;
  v.center = Eigen::Vector2d(5, -3);
  v.gsd = 0.2;
  v.width = 320;
  v.height = 240;
  const Eigen::Matrix<double, 2, 3> model_from_pixel = v.ModelFromPixelMatrix();
  s.nadir_json = (dir / "nadir.json").string();
  WriteNadirViewJson(s.nadir_json, v, "leveled", "points");

  // REG.json: the perfect registration, render pixel -> satellite pixel,
  // fitted as a similarity to the exact chain.
  std::vector<Eigen::Vector2d> query, sat;
  for (int i = 0; i <= 8; ++i) {
    for (int j = 0; j <= 8; ++j) {
      const Eigen::Vector2d q(-0.5 + v.width * i / 8.0, -0.5 + v.height * j / 8.0);
      const Eigen::Vector2d xy = model_from_pixel.leftCols<2>() * q + model_from_pixel.col(2);
      const Eigen::Vector3d llh = s.TrueWgs84FromLeveled({xy.x(), xy.y(), 0});
      const Eigen::Vector2d m = MercatorFromWgs84(llh.x(), llh.y());
      query.push_back(q);
      sat.push_back({(m.x() - gt[0]) / gt[1] - 0.5, (m.y() - gt[3]) / gt[5] - 0.5});
    }
  }
  const Sim2 sat_from_query = *EstimateSim2Umeyama(query, sat);
  Json reg;
  reg["status"] = "ok";
  reg["reason"] = "";
  reg["satellite_from_query"] = JsonFromMatrix(sat_from_query.ToMatrix2x3());
  reg["scale"] = sat_from_query.scale;
  reg["rotation_deg"] = sat_from_query.angle_rad * 180 / M_PI;
  reg["num_matches"] = 500;
  reg["num_inliers"] = 400;
  reg["inlier_ratio"] = 0.8;
  reg["confidence"] = 0.97;
  reg["residual_px"] = 0.0;
  s.register_json = (dir / "register.json").string();
  WriteJsonFileAtomic(s.register_json, reg);
  return s;
}

// What the pipeline reads from the files (level.json and nadir.json through
// their owners' readers; the truth here), REG.json through georef's reader.
inline GeorefInputs InputsOf(const SyntheticGeoref& s) {
  GeorefInputs in;
  in.leveled_from_model = s.leveled_from_model;
  in.nadir = s.nadir;
  in.registration = ReadRegistrationJson(s.register_json);
  return in;
}

}  // namespace testing_georef
}  // namespace geoalign
