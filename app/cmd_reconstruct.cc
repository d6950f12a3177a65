#include <filesystem>

#include "app/cli.h"
#include "app/commands.h"
#include "core/error.h"
#include "core/log.h"
#include "core/subprocess.h"
#include "core/workspace_lock.h"
#include "reconstruct/reconstruct.h"

namespace geoalign {

int RunReconstruct(int argc, char** argv) {
  CLI::App app("COLMAP structure from motion on the CPU, ground plane and levelling",
               "reconstruct");
  CommonFlags common;
  AddCommonFlags(&app, &common);
  std::string images, workspace, matcher = "auto", mixed = "split", level_up = "auto";
  ReconstructOptions o;
  app.add_option("--images", images, "Folder of photos")->required();
  app.add_option("--workspace", workspace, "Workspace folder")->required();
  app.add_option("--camera-model", o.camera_model, "COLMAP camera model")->capture_default_str();
  app.add_option("--single-camera", o.single_camera, "One camera for all photos (per size)")
      ->capture_default_str();
  app.add_option("--mixed-sizes", mixed,
                 "Photos of several sizes: split (a camera per size) or error")
      ->check(CLI::IsMember({"split", "error"}))
      ->capture_default_str();
  app.add_option("--max-image-size", o.max_image_size, "SIFT image size (px)")
      ->capture_default_str();
  app.add_option("--max-num-features", o.max_num_features, "SIFT features per photo")
      ->capture_default_str();
  app.add_option("--first-octave", o.first_octave, "SIFT first octave (-1 = upsampled)")
      ->capture_default_str();
  app.add_option("--matcher", matcher, "auto, exhaustive, sequential or spatial")
      ->check(CLI::IsMember({"auto", "exhaustive", "sequential", "spatial"}))
      ->capture_default_str();
  app.add_option("--exhaustive-max-images", o.exhaustive_max_images,
                 "auto: exhaustive up to N photos")
      ->capture_default_str();
  app.add_option("--keep-largest-model", o.keep_largest_model,
                 "Several partial models: keep the largest (else fail)")
      ->capture_default_str();
  app.add_option("--colmap", o.colmap_executable, "COLMAP executable")->capture_default_str();
  app.add_option("--ground-threshold", o.ground.threshold_fraction,
                 "Plane inlier threshold, fraction of the scene scale")
      ->capture_default_str();
  app.add_option("--level-up", level_up,
                 "Levelled +Z: auto (gravity from GPS heights or the gimbal when they are precise, "
                 "else the ground normal) or ground (always the ground normal)")
      ->check(CLI::IsMember({"auto", "ground"}))
      ->capture_default_str();
  app.add_flag_callback(
      "--colmap-focal", [&o] { o.focal.enabled = false; },
      "Keep the focal COLMAP refined (by default it is weighed against the EXIF's: on near-nadir "
      "flights the focal and the flight height trade off)");
  if (auto code = ParseCommandLine(&app, argc, argv)) return *code;
  RequireDirectory(images, "--images");
  o.num_threads = common.threads;
  o.matcher = MatcherTypeFromName(matcher);
  o.level_up = LevelUpFromName(level_up);
  o.mixed_sizes = mixed == "error" ? MixedSizes::kError : MixedSizes::kSplitCameras;
  CliSession session(common);
  InstallInterruptHandlers();
  std::error_code ec;
  std::filesystem::create_directories(workspace, ec);
  if (ec) throw BadInput(workspace, "cannot create the workspace: " + ec.message());
  const WorkspaceLock lock(workspace, "reconstruct");
  if (!lock.took_over().empty()) {
    LogWarning("took over a stale workspace lock (" + lock.took_over() + "): its process is gone");
  }
  const ReconstructReport r = ReconstructWorkspace(o, images, workspace, session.progress());
  // A COLMAP stopped by the signal is the interruption, not a failed reconstruction.
  if (r.status != ReconstructStatus::kOk) ThrowIfInterrupted("reconstruct");
  ThrowIfFailed(r);  // the report is written either way; the error maps to the exit code
  LogInfo("registered " + std::to_string(r.registered.size()) + " of " +
          std::to_string(r.scan.images.size()) + " photos, " + std::to_string(r.num_points) +
          " points; wrote " + workspace + "/model_leveled and level.json");
  return 0;
}

}  // namespace geoalign
