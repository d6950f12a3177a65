#include "merge/merge.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/registration/icp.h>

#include "core/cancel.h"
#include "core/error.h"
#include "core/file_util.h"
#include "core/options.h"
#include "core/ply_io.h"
#include "core/timer.h"
#include "core/umeyama.h"
#include "georef/apply.h"
#include "georef/crs.h"
#include "georef/export.h"
#include "georef/georef.h"
#include "reconstruct/workspace.h"

namespace geoalign {

namespace fs = std::filesystem;

bool MergeOptions::IsValid(std::string* error) const {
  if (output_epsg < 0) return *error = "--epsg must be a positive EPSG code", false;
  if (!(overlap_radius_m > 0)) return *error = "overlap radius must be > 0", false;
  if (plane_neighbors < 3) return *error = "plane neighbours must be >= 3", false;
  if (min_overlap_points < 3) return *error = "min overlap points must be >= 3", false;
  if (icp_max_iterations < 1) return *error = "ICP iterations must be >= 1", false;
  return true;
}

namespace {

using Cloud = pcl::PointCloud<pcl::PointXYZ>;

struct LoadedModel {
  fs::path workspace;
  GeorefResult georef;
  PointCloud points;               // common ENU, origin zero
  std::vector<PosedImage> images;  // cam_from_common-ENU
  Sim3 common_from_model;
  bool has_splats = false;
  fs::path splats;  // the splat model (frame of WS/model), when it has one
};

// The splats of a workspace: WS/splats.ply, else the file its render used
// (georef.json's `splats.source`, written when `run --splats FILE` rendered
// them); empty when neither exists.
fs::path SplatsOfWorkspace(const fs::path& ws, const fs::path& georef_json) {
  std::error_code ec;
  if (fs::is_regular_file(ws / "splats.ply", ec)) return ws / "splats.ply";
  try {
    const Json g = ReadJsonFile(georef_json);
    if (g.contains("splats") && g["splats"].is_object()) {
      fs::path p = g["splats"].value("source", "");
      if (!p.empty() && fs::is_regular_file(p, ec)) return p;
    }
  } catch (const std::exception&) {
    // georef.json itself was read (and checked) by ReadGeorefJson.
  }
  return {};
}

// ENU_a -> ENU_b is exactly rigid (both are Cartesian frames of ECEF): fit it
// on a few points converted through WGS84.
Sim3 CommonFromEnu(const LocalEnu& from, const LocalEnu& to) {
  std::vector<Eigen::Vector3d> src, dst;
  for (double x : {-500.0, 500.0}) {
    for (double y : {-500.0, 500.0}) {
      for (double z : {-50.0, 150.0}) {
        const Eigen::Vector3d p(x, y, z);
        const Eigen::Vector3d lla = from.Wgs84FromEnu(p);
        src.push_back(p);
        dst.push_back(to.EnuFromWgs84(lla.x(), lla.y(), lla.z()));
      }
    }
  }
  auto fit = EstimateSim3Umeyama(src, dst, /*estimate_scale=*/false);
  if (!fit) throw std::runtime_error("ENU to ENU fit failed");
  return *fit;
}

Cloud::Ptr ToPcl(const PointCloud& c) {
  Cloud::Ptr out(new Cloud);
  out->reserve(c.size());
  for (const auto& p : c.positions) out->push_back(pcl::PointXYZ(p.x(), p.y(), p.z()));
  return out;
}

// How far apart `b`'s own points are: the median distance to the k-th
// nearest neighbour (over up to 1000 points).
double KthNeighbourSpacing(const Cloud& b, const pcl::KdTreeFLANN<pcl::PointXYZ>& tree_b, int k) {
  std::vector<int> idx;
  std::vector<float> dist2;
  std::vector<double> d;
  const size_t step = std::max<size_t>(1, b.size() / 1000);
  for (size_t i = 0; i < b.size(); i += step) {
    if (tree_b.nearestKSearch(b[i], k + 1, idx, dist2) == k + 1)
      d.push_back(std::sqrt(dist2.back()));
  }
  if (d.empty()) return 0.0;
  std::nth_element(d.begin(), d.begin() + d.size() / 2, d.end());
  return d[d.size() / 2];
}

// Point-to-plane distances of `a`'s points that overlap `b`: those whose k
// nearest neighbours in `b` lie within the overlap radius, widened to twice
// b's own neighbour spacing so that a sparse SfM model still counts.
std::vector<double> SurfaceDistances(const Cloud& a, const Cloud::Ptr& b,
                                     const pcl::KdTreeFLANN<pcl::PointXYZ>& tree_b,
                                     const MergeOptions& o,
                                     std::vector<int>* overlapping = nullptr) {
  std::vector<double> d;
  std::vector<int> idx;
  std::vector<float> dist2;
  const double r =
      std::max(o.overlap_radius_m, 2.0 * KthNeighbourSpacing(*b, tree_b, o.plane_neighbors));
  const float r2 = static_cast<float>(r * r);
  for (int i = 0; i < static_cast<int>(a.size()); ++i) {
    if ((i & 4095) == 0) ThrowIfInterrupted("the overlap residual");
    if (tree_b.nearestKSearch(a[i], o.plane_neighbors, idx, dist2) < o.plane_neighbors) continue;
    if (dist2.back() > r2) continue;  // b has no surface here
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (int j : idx) mean += (*b)[j].getVector3fMap().cast<double>();
    mean /= idx.size();
    Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
    for (int j : idx) {
      const Eigen::Vector3d q = (*b)[j].getVector3fMap().cast<double>() - mean;
      cov += q * q.transpose();
    }
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(cov);
    const Eigen::Vector3d n = es.eigenvectors().col(0);
    d.push_back(std::abs(n.dot(a[i].getVector3fMap().cast<double>() - mean)));
    if (overlapping) overlapping->push_back(i);
  }
  return d;
}

double Median(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

// Pairwise and pooled overlap residuals.
std::optional<double> OverlapResiduals(const std::vector<LoadedModel>& models,
                                       const MergeOptions& o,
                                       std::vector<MergePairResidual>* pairs) {
  std::vector<Cloud::Ptr> clouds;
  std::vector<pcl::KdTreeFLANN<pcl::PointXYZ>> trees(models.size());
  for (size_t i = 0; i < models.size(); ++i) {
    clouds.push_back(ToPcl(models[i].points));
    if (!clouds[i]->empty()) trees[i].setInputCloud(clouds[i]);
  }
  pairs->clear();
  std::vector<double> pooled;
  for (size_t a = 0; a < models.size(); ++a) {
    for (size_t b = a + 1; b < models.size(); ++b) {
      if (clouds[a]->empty() || clouds[b]->empty()) continue;
      std::vector<double> d = SurfaceDistances(*clouds[a], clouds[b], trees[b], o);
      const std::vector<double> back = SurfaceDistances(*clouds[b], clouds[a], trees[a], o);
      d.insert(d.end(), back.begin(), back.end());
      if (static_cast<int>(d.size()) < o.min_overlap_points) continue;
      pairs->push_back(
          {static_cast<int>(a), static_cast<int>(b), static_cast<int>(d.size()), Median(d)});
      pooled.insert(pooled.end(), d.begin(), d.end());
    }
  }
  if (pooled.empty()) return std::nullopt;
  return Median(pooled);
}

// ICP of model i's overlapping points onto model 0; returns false when they
// do not overlap enough or ICP does not converge.
bool RefineOnto(const LoadedModel& target, LoadedModel* source, const MergeOptions& o,
                std::string* note) {
  Cloud::Ptr tgt = ToPcl(target.points);
  Cloud::Ptr src_all = ToPcl(source->points);
  if (tgt->empty() || src_all->empty()) return false;
  pcl::KdTreeFLANN<pcl::PointXYZ> tree;
  tree.setInputCloud(tgt);
  std::vector<int> overlapping;
  SurfaceDistances(*src_all, tgt, tree, o, &overlapping);
  if (static_cast<int>(overlapping.size()) < o.min_overlap_points) return false;
  Cloud::Ptr src(new Cloud);
  for (int i : overlapping) src->push_back((*src_all)[i]);
  pcl::IterativeClosestPoint<pcl::PointXYZ, pcl::PointXYZ> icp;
  icp.setInputSource(src);
  icp.setInputTarget(tgt);
  icp.setMaxCorrespondenceDistance(o.overlap_radius_m);
  icp.setMaximumIterations(o.icp_max_iterations);
  icp.setTransformationEpsilon(1e-10);
  Cloud aligned;
  icp.align(aligned);
  if (!icp.hasConverged()) return false;
  const Eigen::Matrix4d m = icp.getFinalTransformation().cast<double>();
  const Eigen::Matrix3d r = m.topLeftCorner<3, 3>();
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(r, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Matrix3d r_ortho = svd.matrixU() * svd.matrixV().transpose();
  const Sim3 delta(1.0, Eigen::Quaterniond(r_ortho), m.topRightCorner<3, 1>());
  TransformPointCloud(delta, &source->points, Eigen::Vector3d::Zero());
  TransformPosedImages(delta, &source->images);
  source->common_from_model = delta * source->common_from_model;
  *note = "ICP moved " + source->workspace.string() + " by " +
          std::to_string(delta.translation.norm()) + " m";
  return true;
}

LoadedModel LoadModel(const fs::path& ws, const LocalEnu* common) {
  LoadedModel m;
  m.workspace = ws;
  const fs::path georef_json = ws / "georef.json";
  std::error_code ec;
  if (!fs::exists(georef_json, ec)) {
    throw BadInput(ws.string(),
                   "not georeferenced (no georef.json): run geoalign run or georef first");
  }
  m.georef = ReadGeorefJson(georef_json.string());
  const LeveledWorkspace lw = LoadLeveledWorkspace(ws);
  const LocalEnu enu = m.georef.Enu();
  const Sim3 common_from_enu = common ? CommonFromEnu(enu, *common) : Sim3();
  const Sim3 common_from_leveled = common_from_enu * m.georef.enu_from_leveled;
  m.common_from_model = common_from_leveled * m.georef.leveled_from_model;
  m.points = lw.points;
  TransformPointCloud(common_from_leveled, &m.points, Eigen::Vector3d::Zero());
  m.images = lw.images;
  for (PosedImage& im : m.images) {  // as the workspace's own cameras.csv has them
    const Eigen::Vector3d c = CorrectCameraSpread(m.georef.uncertainty, CameraCenter(im));
    im.cam_from_world.translation = -(im.cam_from_world.rotation * c);
  }
  TransformPosedImages(common_from_leveled, &m.images);
  m.splats = SplatsOfWorkspace(ws, georef_json);
  m.has_splats = !m.splats.empty();
  return m;
}

// 1. The workspaces in the first one's ENU frame.
std::vector<LoadedModel> LoadModels(const std::vector<fs::path>& workspaces,
                                    const ProgressCallback& progress) {
  const int n = static_cast<int>(workspaces.size());
  std::vector<LoadedModel> models;
  models.push_back(LoadModel(workspaces[0], nullptr));
  const LocalEnu common = models[0].georef.Enu();
  ReportProgress(progress, "merge: load", 1, n);
  for (int i = 1; i < n; ++i) {
    ThrowIfInterrupted("loading the workspaces");
    models.push_back(LoadModel(workspaces[i], &common));
    ReportProgress(progress, "merge: load", i + 1, n);
  }
  return models;
}

// 2. The overlap residual, and with `refine` ICP of every model onto the first.
void OverlapAndRefine(const MergeOptions& o, std::vector<LoadedModel>* models,
                      MergeReport* report) {
  const int n = static_cast<int>(models->size());
  report->overlap_residual_m = OverlapResiduals(*models, o, &report->pairs);
  if (!o.refine || n < 2) return;
  report->overlap_residual_before_m = report->overlap_residual_m;
  for (int i = 1; i < n; ++i) {
    ThrowIfInterrupted("the ICP refinement");
    std::string note;
    if (RefineOnto((*models)[0], &(*models)[i], o, &note)) {
      report->warnings.push_back(note);
    } else {
      report->warnings.push_back((*models)[i].workspace.string() +
                                 ": not refined (too little overlap with " +
                                 (*models)[0].workspace.string() + " or ICP did not converge)");
    }
  }
  report->overlap_residual_m = OverlapResiduals(*models, o, &report->pairs);
}

// 3. Cameras and points in the output CRS (exact, per point); the models' summaries.
void GeolocateModels(const std::vector<LoadedModel>& models, const LocalEnu& common,
                     const CrsTransform& crs, std::vector<GeolocatedCamera>* cameras,
                     PointCloud* merged, MergeReport* report) {
  bool origin_set = false;
  for (const auto& m : models) {
    for (const auto& im : m.images) {
      const Eigen::Vector3d c = CameraCenter(im);
      const Eigen::Vector3d lla = common.Wgs84FromEnu(c);
      GeolocatedCamera g;
      g.image = im.name;
      g.lat = lla.x();
      g.lon = lla.y();
      g.alt_m = lla.z();
      g.yaw_deg = CameraYawDeg(im.cam_from_world);
      g.enu = c;
      const Eigen::Vector2d xy = crs.CrsFromWgs84(lla.x(), lla.y());
      g.crs = Eigen::Vector3d(xy.x(), xy.y(), lla.z());
      cameras->push_back(g);
    }
    for (size_t k = 0; k < m.points.size(); ++k) {
      const Eigen::Vector3d lla = common.Wgs84FromEnu(m.points.positions[k]);
      const Eigen::Vector2d xy = crs.CrsFromWgs84(lla.x(), lla.y());
      const Eigen::Vector3d p(xy.x(), xy.y(), lla.z());
      if (!origin_set) {
        merged->origin = Eigen::Vector3d(std::round(p.x()), std::round(p.y()), 0.0);
        origin_set = true;
      }
      merged->positions.push_back(p - merged->origin);
      if (!m.points.colors.empty()) {
        merged->colors.push_back(m.points.colors[k]);
      } else {
        merged->colors.push_back({160, 160, 160});
      }
    }
    MergeModelSummary s;
    s.workspace = m.workspace.string();
    s.num_cameras = static_cast<int>(m.images.size());
    s.num_points = static_cast<int>(m.points.size());
    s.has_splats = m.has_splats;
    s.splats = m.splats.string();
    report->models.push_back(s);
  }
}

// 4. Splats (model frame) through the output CRS's local similarity, when
// any workspace has them (empty when none has): DIR/splats.ply's content.
GaussianSplats MergeSplats(const std::vector<LoadedModel>& models, const LocalEnu& common,
                           const CrsTransform& crs, const Eigen::Vector3d& origin,
                           MergeReport* report) {
  GaussianSplats all;
  bool any_splats = false;
  for (const auto& m : models) any_splats |= m.has_splats;
  if (!any_splats) return all;
  std::vector<Eigen::Vector3d> src, dst;
  for (double x : {-300.0, 300.0}) {
    for (double y : {-300.0, 300.0}) {
      for (double z : {-30.0, 120.0}) {
        const Eigen::Vector3d lla = common.Wgs84FromEnu({x, y, z});
        const Eigen::Vector2d xy = crs.CrsFromWgs84(lla.x(), lla.y());
        src.emplace_back(x, y, z);
        dst.emplace_back(xy.x(), xy.y(), lla.z());
      }
    }
  }
  const Sim3 crs_from_common = *EstimateSim3Umeyama(src, dst, true);
  for (const auto& m : models) {
    if (!m.has_splats) continue;
    GaussianSplats s = ReadSplatsPly(m.splats.string());
    TransformSplats(crs_from_common * m.common_from_model, &s, origin);
    if (all.size() == 0) {
      all = std::move(s);
      continue;
    }
    if (s.sh_degree != all.sh_degree) {
      report->warnings.push_back(m.splats.string() + ": SH degree differs, skipped");
      continue;
    }
    auto append = [](std::vector<float>* a, const std::vector<float>& b) {
      a->insert(a->end(), b.begin(), b.end());
    };
    append(&all.positions, s.positions);
    append(&all.sh, s.sh);
    append(&all.opacity_logit, s.opacity_logit);
    append(&all.log_scales, s.log_scales);
    append(&all.rotations, s.rotations);
  }
  return all;
}

}  // namespace

Json JsonFromMergeOptions(const MergeOptions& o) {
  return {{"output_epsg", o.output_epsg},
          {"refine", o.refine},
          {"overlap_radius_m", o.overlap_radius_m},
          {"plane_neighbors", o.plane_neighbors},
          {"min_overlap_points", o.min_overlap_points},
          {"icp_max_iterations", o.icp_max_iterations}};
}

MergeReport MergeWorkspaces(const std::vector<fs::path>& workspaces, const fs::path& out_dir,
                            const MergeOptions& o, const ProgressCallback& progress) {
  ThrowIfInvalid(o, "merge options");
  if (workspaces.empty()) throw UsageError("--workspaces: at least one workspace");
  const Stopwatch watch;
  MergeReport report;
  report.options = JsonFromMergeOptions(o);
  std::vector<LoadedModel> models = LoadModels(workspaces, progress);  // 1
  const LocalEnu common = models[0].georef.Enu();
  report.origin_lat = common.lat0();
  report.origin_lon = common.lon0();
  report.origin_h = common.h0();
  report.epsg = o.output_epsg > 0 ? o.output_epsg : models[0].georef.epsg;
  CrsTransform crs(report.epsg);
  if (crs.IsGeographic()) throw UsageError("--epsg: the merged frame needs a projected CRS");
  OverlapAndRefine(o, &models, &report);  // 2
  ReportProgress(progress, "merge: residual", 1, 1);

  std::vector<GeolocatedCamera> cameras;  // 3
  PointCloud merged;
  GeolocateModels(models, common, crs, &cameras, &merged, &report);
  const GaussianSplats splats = MergeSplats(models, common, crs, merged.origin, &report);  // 4
  // Every input read: an interruption before this point leaves DIR as it was;
  // after it the outputs are written (each atomically) and the merge ends.
  ThrowIfInterrupted("before writing the merged outputs");
  fs::create_directories(out_dir);
  const std::string crs_comment = "geoalign merge: EPSG:" + std::to_string(report.epsg);
  WriteCamerasCsv((out_dir / "cameras.csv").string(), cameras);
  WritePointsPly((out_dir / "points.ply").string(), merged, {crs_comment});
  const bool any_splats =
      std::any_of(models.begin(), models.end(), [](const LoadedModel& m) { return m.has_splats; });
  if (any_splats) WriteSplatsPly((out_dir / "splats.ply").string(), splats, {crs_comment});
  report.time_s = watch.Seconds();
  WriteJsonFileAtomic(out_dir / "merge.json", MergeReportToJson(report));
  return report;
}

Json MergeReportToJson(const MergeReport& r) {
  Json j;
  j["epsg"] = r.epsg;
  j["origin"] = {{"lat", r.origin_lat}, {"lon", r.origin_lon}, {"h", r.origin_h}};
  Json models = Json::array();
  for (const auto& m : r.models) {
    models.push_back({{"workspace", m.workspace},
                      {"num_cameras", m.num_cameras},
                      {"num_points", m.num_points},
                      {"has_splats", m.has_splats},
                      {"splats", m.has_splats ? Json(m.splats) : Json()}});
  }
  j["models"] = models;
  j["overlap_residual_m"] = r.overlap_residual_m ? Json(*r.overlap_residual_m) : Json();
  if (r.overlap_residual_before_m || !r.pairs.empty()) {
    j["overlap_residual_before_refine_m"] =
        r.overlap_residual_before_m ? Json(*r.overlap_residual_before_m) : Json();
  }
  Json pairs = Json::array();
  for (const auto& p : r.pairs) {
    pairs.push_back({{"a", p.a},
                     {"b", p.b},
                     {"num_overlap_points", p.num_overlap_points},
                     {"median_m", p.median_m}});
  }
  j["pairs"] = pairs;
  j["warnings"] = r.warnings;
  j["time_s"] = r.time_s;
  if (!r.options.is_null()) j["options"] = r.options;
  return j;
}

}  // namespace geoalign
