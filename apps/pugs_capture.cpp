// pugs_capture: the C++ steps of a real capture (scripts/capture_to_scene.sh runs them around
// colmap). `frames` picks sharp frames from a video or a photo folder; `scene` turns an
// undistorted COLMAP reconstruction into a pugs scene with object masks as alpha, metric scale
// from an ArUco marker, a known object height or the language model's size estimate, and
// capture.json.
#include <filesystem>

#include "pugs/capture/capture_scene.h"
#include "pugs/capture/frames.h"
#include "pugs/core/app.h"
#include "pugs/core/error.h"
#include "pugs/core/log.h"

int main(int argc, char** argv) {
  pugs::App app({"pugs_capture",
                 "Real captures: sharp frames from a video or photos (frames), then object masks, metric scale and "
                 "a pugs scene from the undistorted COLMAP reconstruction (scene).",
                 "pugs_capture frames VIDEO_OR_FOLDER OUT_FRAMES [options] | pugs_capture scene UNDISTORTED OUT_SCENE [options]",
                 "pugs_capture scene work/undistorted scene/ --marker-length 0.05 --frames work/frames"});
  std::string mode, input, output;
  pugs::capture::FrameOptions frames;
  pugs::capture::CaptureSceneOptions scene;
  auto& cli = app.cli();
  cli.add_option("mode", mode, "frames or scene")->required()->check(CLI::IsMember({"frames", "scene"}));
  cli.add_option("input", input,
                 "frames: a video file or a folder of .jpg/.png photos; scene: colmap image_undistorter's output "
                 "folder (images/ + sparse/)")
      ->required();
  cli.add_option("output", output,
                 "frames: folder for the kept frames and frames.json; scene: the scene folder (replaced when done)")
      ->required();
  const std::string f = "Frames", m = "Scale", r = "Registration", o = "Object masks";
  cli.add_option("--every", frames.every, "Keep the sharpest frame of every N consecutive frames")
      ->capture_default_str()->group(f);
  cli.add_option("--blur-ratio", frames.blur_ratio,
                 "Drop kept frames whose sharpness (variance of the Laplacian) is below this fraction of the median")
      ->capture_default_str()->group(f);
  cli.add_option("--max-size", frames.max_size, "Downscale frames to at most this longer side in pixels (0 = keep)")
      ->capture_default_str()->group(f);
  cli.add_option("--max-frames", frames.max_frames, "Keep at most this many frames, evenly spread (0 = all)")
      ->capture_default_str()->group(f);
  cli.add_option("--marker-length", scene.marker.length_m,
                 "Side of the printed ArUco marker's black square in metres (0 = no marker)")
      ->capture_default_str()->group(m);
  cli.add_option("--marker-dict", scene.marker.dictionary, "ArUco dictionary (DICT_4X4_50, DICT_6X6_250, ...)")
      ->capture_default_str()->group(m);
  cli.add_option("--marker-id", scene.marker.id, "Marker id to use (-1 = the one seen in most views)")
      ->capture_default_str()->group(m);
  cli.add_option("--marker-min-views", scene.marker.min_views, "Views the marker must be found in")
      ->capture_default_str()->group(m);
  cli.add_option("--object-height", scene.object_height_m,
                 "Known height of the object above the table in metres: the scale when there is no marker, a "
                 "cross-check when there is (0 = unknown)")
      ->capture_default_str()->group(m);
  cli.add_option("--scale-from-answer", scene.scale_answer,
                 "Language-model answer (pugs_vlm's materials.json or a raw answer) whose object_size_m gives the "
                 "scale when there is no marker and no --object-height (with either it is only compared)")
      ->group(m);
  cli.add_option("--size-min-uncertainty", scene.size_scale.min_uncertainty,
                 "Floor of the relative uncertainty of each size the answer gives")
      ->capture_default_str()->group(m);
  cli.add_option("--frames", scene.frames_folder, "The frames given to COLMAP, to check how many registered")->group(r);
  cli.add_option("--min-registered-fraction", scene.min_registered_fraction,
                 "Refuse when fewer of the frames registered")
      ->capture_default_str()->group(r);
  cli.add_option("--min-registered", scene.min_registered, "Refuse when fewer frames registered")
      ->capture_default_str()->group(r);
  cli.add_option("--plane-threshold", scene.object.plane_threshold,
                 "Table RANSAC inlier distance, fraction of the median camera distance")
      ->capture_default_str()->group(o);
  cli.add_option("--min-height", scene.object.min_height,
                 "Object points lie this far above the table, fraction of the camera distance")
      ->capture_default_str()->group(o);
  cli.add_option("--search-radius", scene.object.search_radius,
                 "Object points lie this close to the vertical through the cameras' target, fraction of the camera distance")
      ->capture_default_str()->group(o);
  cli.add_option("--grabcut-iterations", scene.object.grabcut_iterations, "GrabCut iterations per view")
      ->capture_default_str()->group(o);
  cli.add_option("--grabcut-max-size", scene.object.grabcut_max_size, "GrabCut runs on images downscaled to this longer side")
      ->capture_default_str()->group(o);
  cli.add_option("--hull-resolution", scene.object.hull_resolution, "Visual hull voxels along the object's longest side")
      ->capture_default_str()->group(o);
  cli.add_option("--hull-tolerance", scene.object.hull_tolerance,
                 "Fraction of the views seeing a hull voxel that may call it background")
      ->capture_default_str()->group(o);
  cli.add_option("--min-object-points", scene.object.min_object_points, "Sparse points the object must have")
      ->capture_default_str()->group(o);

  return app.Run(argc, argv, [&] {
    // An option of the other mode is a mistake, not something to ignore.
    for (const CLI::Option* option : cli.get_options()) {
      const bool frames_option = option->get_group() == f;
      const bool scene_option = option->get_group() == m || option->get_group() == r || option->get_group() == o;
      if (option->count() > 0 && ((mode == "frames" && scene_option) || (mode == "scene" && frames_option)))
        throw pugs::OptionError(option->get_name() + " is not an option of pugs_capture " + mode);
    }
    pugs::TicToc timer;
    if (mode == "frames") {
      pugs::CheckOptions(frames);
      pugs::LogHighlight("Extracting frames from " + input);
      const auto report = pugs::capture::ExtractFrames(input, output, frames);
      timer.LogDone(report.KeptCount(), "frames kept");
      pugs::LogInfo("  " + std::to_string(report.frames_read) + " read, " + std::to_string(report.candidates.size()) +
                    " candidates, " + std::to_string(report.candidates.size() - report.KeptCount()) + " dropped (sharpness threshold " +
                    std::to_string(report.threshold) + "); " + std::to_string(report.width) + "x" + std::to_string(report.height));
      return;
    }
    pugs::CheckOptions(scene);
    if (!std::filesystem::is_directory(input)) throw pugs::DataError(input, "no such folder");
    pugs::LogHighlight("Building the scene from " + input);
    const auto summary = pugs::capture::BuildCaptureScene(input, output, scene);
    timer.LogDone(summary.registered, "views");
    pugs::LogInfo("  scale: " + summary.scale_source + ", " + std::to_string(summary.metres_per_unit) +
                  " m per COLMAP unit; object height " + std::to_string(summary.hull_height_m) +
                  "; mean mask fraction " + std::to_string(summary.mean_mask_fraction) + "; wrote " + output);
  });
}
