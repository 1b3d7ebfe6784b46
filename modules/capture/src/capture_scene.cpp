#include "pugs/capture/capture_scene.h"

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>

#include "pugs/capture/frames.h"
#include "pugs/core/atomic_file.h"
#include "pugs/core/error.h"
#include "pugs/core/log.h"
#include "pugs/io/colmap.h"
#include "pugs/io/image.h"
#include "pugs/io/scene.h"

namespace pugs::capture {
namespace {

using json = nlohmann::json;

int CountImages(const std::filesystem::path& folder) {
  int n = 0;
  for (const auto& entry : std::filesystem::directory_iterator(folder)) {
    std::string ext = entry.path().extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
    n += entry.is_regular_file() && (ext == ".png" || ext == ".jpg" || ext == ".jpeg");
  }
  return n;
}

json Vec(const Eigen::Vector3d& v) { return json::array({v.x(), v.y(), v.z()}); }

}  // namespace

CaptureSceneSummary BuildCaptureScene(const std::filesystem::path& undistorted, const std::filesystem::path& out,
                                      const CaptureSceneOptions& options) {
  CheckOptions(options);
  // The scene folder is written as a whole (a previous capture's images, model and reports go;
  // other files are carried over). A subfolder it does not write is refused now, before the
  // masks and the hull, not after them.
  auto owned = [](const std::string& name) {
    return name == "images" || name == "colmap" || name == "transforms.json" || name == "capture.json";
  };
  CheckFolderCanBeWrittenAtomically(std::filesystem::absolute(out).lexically_normal(), owned);
  CaptureSceneSummary summary;
  TicToc timer;
  const std::filesystem::path model_folder = io::FindColmapModelFolder(undistorted);
  if (model_folder.empty())
    throw DataError(undistorted, "no COLMAP model here (expected sparse/ from colmap image_undistorter)");
  const io::ColmapModel model = io::ReadColmapModel(model_folder);
  summary.registered = static_cast<int>(model.images.size());
  if (!options.frames_folder.empty()) {
    if (!std::filesystem::is_directory(options.frames_folder))
      throw DataError(options.frames_folder, "frames folder does not exist");
    summary.frames = CountImages(options.frames_folder);
  }
  const int needed = std::max(options.min_registered,
                              static_cast<int>(std::ceil(options.min_registered_fraction * summary.frames)));
  if (summary.registered < needed)
    throw DataError(undistorted, "COLMAP registered only " + std::to_string(summary.registered) +
                                     (summary.frames ? " of " + std::to_string(summary.frames) : std::string()) +
                                     " frames (need " + std::to_string(needed) +
                                     "); try: film more slowly with more overlap (at most ~10 degrees between kept "
                                     "frames), keep the object in the middle, add texture around it (a newspaper under "
                                     "it), avoid reflections, or run with --matcher exhaustive and a smaller --every");
  const std::filesystem::path image_folder = undistorted / "images";
  std::vector<CaptureView, Eigen::aligned_allocator<CaptureView>> views;
  ProgressReporter progress("Loading images", model.images.size());
  for (const auto& [image_id, image] : model.images) {
    const io::Camera& camera = model.cameras.at(image.camera_id);
    if (!camera.IsPinhole())
      throw DataError(model_folder, "camera " + std::to_string(camera.camera_id) +
                                        " is not a pinhole camera: run colmap image_undistorter --output_type COLMAP first");
    CaptureView view;
    view.name = image.name;
    view.posed.camera = camera.PinholePart();
    view.posed.cam_from_world = image.CamFromWorld();
    // Checked first: OpenCV's imread logs its own line for a missing file.
    if (!std::filesystem::is_regular_file(image_folder / image.name))
      throw DataError(image_folder / image.name, "missing (listed in " + model_folder.string() + ")");
    view.image = cv::imread((image_folder / image.name).string(), cv::IMREAD_COLOR);
    if (view.image.empty()) throw DataError(image_folder / image.name, "cannot read this image");
    if (view.image.cols != camera.width || view.image.rows != camera.height)
      throw DataError(image_folder / image.name, "image size differs from its camera's");
    for (std::size_t k = 0; k < image.points2D.size(); ++k)
      if (image.point3D_ids[k] != io::kInvalidPoint3DId) view.observations.emplace_back(image.points2D[k], image.point3D_ids[k]);
    views.push_back(std::move(view));
    progress.Update(views.size());
  }
  progress.Finish();
  PointMap points;
  for (const auto& [id, p] : model.points3D) points[id] = p.xyz;
  timer.LogDone(views.size(), "views");

  // The answer is read first: a missing file or size refuses before the slow steps.
  std::optional<vlm::ObjectSize> answer_size;
  if (!options.scale_answer.empty()) {
    answer_size = ReadAnswerObjectSize(options.scale_answer);
    if (!answer_size && options.marker.length_m <= 0 && options.object_height_m <= 0)
      ScaleFromObjectSize(answer_size, {}, options.scale_answer, options.size_scale);  // throws: no size
  }
  // Scale from the marker first: it is cheap and may refuse.
  json scale_doc;
  std::optional<MarkerScale> marker;
  if (options.marker.length_m > 0) {
    timer.Tic();
    LogHighlight("Detecting ArUco markers ");
    std::vector<MarkerObservation> observations;
    std::vector<PosedCamera, Eigen::aligned_allocator<PosedCamera>> cameras;
    for (std::size_t v = 0; v < views.size(); ++v) {
      for (const MarkerObservation& o : DetectMarkers(views[v].image, options.marker.dictionary, static_cast<int>(v)))
        observations.push_back(o);
      cameras.push_back(views[v].posed);
    }
    marker = ScaleFromMarker(observations, cameras, options.marker, image_folder.string());
    timer.LogDone(marker->views, "views with the marker");
    if (marker->side_spread > 0.05 || std::abs(marker->diagonal_ratio - std::sqrt(2.0)) > 0.05)
      LogWarn("the marker's triangulated sides differ by " + std::to_string(100 * marker->side_spread) +
              " % (diagonal/side " + std::to_string(marker->diagonal_ratio) + "): the scale may be off");
    summary.scale_source = "aruco";
    summary.metres_per_unit = marker->scale;
    summary.relative_uncertainty = 0.5 * marker->side_spread;
  }
  timer.Tic();
  LogHighlight("Extracting the object ");
  const ObjectExtraction object = ExtractObject(views, points, options.object, undistorted.string());
  timer.LogDone(object.hull_voxels, "hull voxels");

  const MeasuredExtent extent{object.hull_height, object.hull_width, object.hull_depth};
  std::optional<SizeScale> size_scale;
  if (answer_size) {
    try {
      size_scale = ScaleFromObjectSize(answer_size, extent, options.scale_answer, options.size_scale);
    } catch (const DataError& e) {
      if (!marker && options.object_height_m <= 0) throw;
      LogWarn(std::string("the answer's object size is not compared: ") + e.what());
    }
  }
  std::string detail;
  if (marker) {
    detail = "ArUco " + options.marker.dictionary + " id " + std::to_string(marker->id) + " (" +
             std::to_string(options.marker.length_m) + " m) triangulated in " + std::to_string(marker->views) +
             " views; uncertainty = half the spread of its four sides";
  } else if (options.object_height_m > 0) {
    summary.scale_source = "known_dimension";
    summary.metres_per_unit = options.object_height_m / object.hull_height;
    summary.relative_uncertainty = object.voxel_size / object.hull_height;
    detail = "known object height " + std::to_string(options.object_height_m) +
             " m against the visual hull's top; uncertainty = one hull voxel";
  } else if (size_scale) {
    summary.scale_source = "language_model";
    summary.metres_per_unit = size_scale->metres_per_unit;
    summary.relative_uncertainty = size_scale->relative_uncertainty;
    detail = size_scale->detail;
    LogWarn("the metric scale comes from the language model's size estimate (about " +
            std::to_string(static_cast<int>(std::lround(100 * size_scale->relative_uncertainty))) +
            " % uncertain): a marker or a measured height is far better");
  } else {
    summary.scale_source = "none";
    summary.metres_per_unit = 1.0;
    LogWarn("no --marker-length, --object-height or --scale-from-answer: the scene keeps COLMAP's arbitrary units "
            "(written as a COLMAP model only, so later stages know it is not metric)");
  }
  const double s = summary.metres_per_unit;
  const bool metric = summary.scale_source != "none";
  summary.hull_height_m = object.hull_height * s;
  LogInfo("  scale " + std::to_string(s) + " m per unit (" + summary.scale_source + "), object height " +
          std::to_string(summary.hull_height_m) + (metric ? " m" : " units"));

  // The new world: table frame (origin at the object's foot point, z up), scaled to metres.
  // x_out = s * R (x - base);  cam_from_out = (R_c R^T, s (R_c base + t_c)).
  const Eigen::Matrix3d rotation = object.table_from_world;
  auto to_out = [&](const Eigen::Vector3d& x) -> Eigen::Vector3d { return s * (rotation * (x - object.base_centre)); };

  const std::filesystem::path target = std::filesystem::absolute(out).lexically_normal();
  WriteFolderAtomically(
      target,
      [&](const std::filesystem::path& staging) {
        std::filesystem::create_directories(staging / "images");
        io::Scene scene;
        scene.root = staging;
        scene.source_format = "capture";
        json masks = json::array();
        for (std::size_t v = 0; v < views.size(); ++v) {
          const CaptureView& view = views[v];
          io::View out_view;
          out_view.name = std::filesystem::path(view.name).stem().string() + ".png";
          out_view.image_path = staging / "images" / out_view.name;
          out_view.camera = view.posed.camera;
          const Rigid3d& pose = view.posed.cam_from_world;
          out_view.cam_from_world.linear() = pose.linear() * rotation.transpose();
          out_view.cam_from_world.translation() =
              s * (pose.linear() * object.base_centre + pose.translation());
          io::Image rgba;
          cv::cvtColor(view.image, rgba.rgb, cv::COLOR_BGR2RGB);
          rgba.rgb.convertTo(rgba.rgb, CV_32FC3, 1.0 / 255.0);
          object.masks[v].convertTo(rgba.alpha, CV_32FC1, 1.0 / 255.0);
          io::SaveImagePng(out_view.image_path, rgba);
          scene.views.push_back(out_view);
          const ViewMaskStats& st = object.stats[v];
          masks.push_back({{"name", out_view.name},
                           {"source", view.name},
                           {"foreground_seeds", st.foreground_seeds},
                           {"background_seeds", st.background_seeds},
                           {"grabcut_fraction", st.grabcut_fraction},
                           {"mask_fraction", st.mask_fraction},
                           {"hull_iou", st.hull_iou}});
          summary.mean_mask_fraction += st.mask_fraction / views.size();
        }
        for (const auto& [id, p] : model.points3D) {
          io::ScenePoint point;
          point.xyz = to_out(p.xyz);
          point.rgb = Eigen::Vector3f(p.rgb[0], p.rgb[1], p.rgb[2]) / 255.0f;
          scene.points.push_back(point);
        }
        io::WriteSceneAsColmap(scene, staging / "colmap/sparse/0", true);
        if (metric) io::WriteSceneAsTransforms(scene, staging / "transforms.json");

        json doc;
        doc["format"] = "pugs.capture/1";
        doc["input"] = undistorted.string();
        doc["scene"] = metric ? "transforms.json (metres)" : "colmap/sparse/0 (arbitrary units)";
        doc["registration"] = {{"registered", summary.registered},
                               {"frames", summary.frames ? json(summary.frames) : json(nullptr)},
                               {"sparse_points", model.points3D.size()}};
        scale_doc["source"] = summary.scale_source;
        scale_doc["metres_per_unit"] = metric ? json(s) : json(nullptr);
        scale_doc["metric"] = metric;
        scale_doc["relative_uncertainty"] =
            summary.relative_uncertainty ? json(*summary.relative_uncertainty) : json(nullptr);
        scale_doc["detail"] = detail;
        if (marker) {
          scale_doc["marker"] = {{"dictionary", options.marker.dictionary},
                                 {"id", marker->id},
                                 {"views", marker->views},
                                 {"length_m", options.marker.length_m},
                                 {"side_model", marker->side_model},
                                 {"sides_model", marker->sides},
                                 {"side_spread", marker->side_spread},
                                 {"diagonal_ratio", marker->diagonal_ratio},
                                 {"reprojection_rms_px", marker->reprojection_rms_px}};
        }
        if (options.object_height_m > 0) {
          scale_doc["object_height"] = {{"given_m", options.object_height_m},
                                        {"hull_height_model", object.hull_height},
                                        {"metres_per_unit", options.object_height_m / object.hull_height}};
          if (marker)
            scale_doc["object_height"]["hull_height_m_by_marker"] = object.hull_height * marker->scale;
        }
        if (size_scale) {
          json terms = json::array();
          for (const SizeScaleTerm& t : size_scale->terms)
            terms.push_back({{"edge", t.edge},
                             {"answer_m", {t.answer_m.low, t.answer_m.high}},
                             {"hull_model", t.measured},
                             {"metres_per_unit", t.metres_per_unit},
                             {"uncertainty", t.uncertainty}});
          scale_doc["language_model"] = {{"answer", options.scale_answer},
                                         {"metres_per_unit", size_scale->metres_per_unit},
                                         {"relative_uncertainty", size_scale->relative_uncertainty},
                                         {"min_uncertainty", options.size_scale.min_uncertainty},
                                         {"terms", terms},
                                         {"used", summary.scale_source == "language_model"},
                                         {"ratio_to_used", size_scale->metres_per_unit / s}};
        } else if (!options.scale_answer.empty()) {
          scale_doc["language_model"] = {
              {"answer", options.scale_answer}, {"used", false}, {"note", "the answer gives no object size"}};
        }
        if (!metric)
          scale_doc["note"] =
              "no marker and no known dimension: rescale with a size estimate (for example the language "
              "model's) before computing a mass";
        doc["scale"] = scale_doc;
        Eigen::Matrix4d out_from_model = Eigen::Matrix4d::Identity();
        out_from_model.topLeftCorner<3, 3>() = s * rotation;
        out_from_model.topRightCorner<3, 1>() = -s * rotation * object.base_centre;
        json m = json::array();
        for (int r = 0; r < 4; ++r)
          m.push_back(
              {out_from_model(r, 0), out_from_model(r, 1), out_from_model(r, 2), out_from_model(r, 3)});
        doc["out_from_colmap"] = m;
        doc["table"] = {{"plane_in_colmap",
                         {object.table.normal.x(), object.table.normal.y(), object.table.normal.z(),
                          object.table.offset}},
                        {"inliers", object.table.inliers},
                        {"plane_out", "z = 0, normal +z"}};
        doc["object"] = {{"axes_point_colmap", Vec(object.axes_point)},
                         {"camera_distance", object.camera_distance * s},
                         {"sparse_points", object.object_points},
                         {"cylinder_radius", object.radius * s},
                         {"cylinder_height", object.height * s},
                         {"hull_voxels", object.hull_voxels},
                         {"voxel_size", object.voxel_size * s},
                         {"hull_height", summary.hull_height_m},
                         {"hull_width", object.hull_width * s},
                         {"hull_depth", object.hull_depth * s},
                         {"units", metric ? "m" : "colmap"}};
        doc["masks"] = masks;
        doc["mean_mask_fraction"] = summary.mean_mask_fraction;
        WriteTextAtomically(staging / "capture.json", doc.dump(2) + "\n");
      },
      owned);
  return summary;
}

}  // namespace pugs::capture
