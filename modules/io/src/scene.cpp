#include "pugs/io/scene.h"

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <cmath>
#include <set>

#include "pugs/core/atomic_file.h"
#include "pugs/core/error.h"
#include "pugs/core/log.h"
#include "pugs/io/colmap.h"

namespace pugs::io {
namespace {

using nlohmann::json;

bool IsImageFile(const std::filesystem::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  return ext == ".png" || ext == ".jpg" || ext == ".jpeg" || ext == ".tif" || ext == ".tiff" ||
         ext == ".exr" || ext == ".bmp";
}

std::vector<std::filesystem::path> SortedImages(const std::filesystem::path& folder) {
  std::vector<std::filesystem::path> files;
  if (!std::filesystem::is_directory(folder)) return files;
  for (const auto& entry : std::filesystem::directory_iterator(folder))
    if (entry.is_regular_file() && IsImageFile(entry.path())) files.push_back(entry.path());
  std::sort(files.begin(), files.end());
  return files;
}

std::string UndistorterCommand(const std::filesystem::path& image_folder, const std::filesystem::path& model_folder) {
  return "colmap image_undistorter --image_path " + image_folder.string() + " --input_path " +
         model_folder.string() + " --output_path " + (model_folder.parent_path() / "undistorted").string() +
         " --output_type COLMAP";
}

// Applies the distortion policy to a camera: returns the pinhole camera to use, and sets
// `distorted` when images must be undistorted on load.
Camera ResolveDistortion(const Camera& camera, const SceneLoadOptions& options, const std::filesystem::path& file,
                         const std::string& fix, std::optional<Camera>* distorted) {
  if (camera.IsPinhole()) return camera.PinholePart();
  const std::string name = CameraModelName(static_cast<int>(camera.model)).value_or("?");
  if (options.distortion == DistortionPolicy::kUndistort && camera.OpenCvDistortion()) {
    *distorted = camera;
    return camera.PinholePart();
  }
  throw DataError(file, "camera " + std::to_string(camera.camera_id) + " uses the distorted model " + name +
                            (options.distortion == DistortionPolicy::kRefuse ? "" : ", which OpenCV cannot undistort") +
                            "; undistort the images first: " + fix);
}

Scene LoadColmapScene(const std::filesystem::path& dir, const std::filesystem::path& model_folder,
                      const SceneLoadOptions& options) {
  const ColmapModel model = ReadColmapModel(model_folder);
  const bool binary = std::filesystem::exists(model_folder / "cameras.bin");
  const std::filesystem::path images_file = model_folder / (binary ? "images.bin" : "images.txt");
  const std::filesystem::path cameras_file = model_folder / (binary ? "cameras.bin" : "cameras.txt");
  std::filesystem::path image_folder;
  if (!options.image_folder.empty()) {
    image_folder = dir / options.image_folder;
  } else {
    for (const auto& candidate : {dir / "images", model_folder.parent_path().parent_path() / "images",
                                  model_folder.parent_path() / "images", dir}) {
      if (std::filesystem::is_directory(candidate)) {
        image_folder = candidate;
        break;
      }
    }
  }
  if (model.images.empty()) throw DataError(images_file, "the model has no registered images");
  Scene scene;
  scene.root = dir;
  scene.source_format = binary ? "colmap-bin" : "colmap-txt";
  for (const auto& [id, image] : model.images) {
    View view;
    view.name = image.name;
    view.image_path = image_folder / image.name;
    if (options.require_images && !std::filesystem::exists(view.image_path))
      throw DataError(images_file, "image " + std::to_string(id) + " names '" + image.name +
                                       "', which does not exist in " + image_folder.string());
    view.camera = ResolveDistortion(model.cameras.at(image.camera_id), options, cameras_file,
                                    UndistorterCommand(image_folder, model_folder), &view.distorted_camera);
    view.cam_from_world = image.CamFromWorld();
    scene.views.push_back(view);
  }
  for (const auto& [id, point] : model.points3D) {
    ScenePoint p;
    p.xyz = point.xyz;
    p.rgb = Eigen::Vector3f(point.rgb[0], point.rgb[1], point.rgb[2]) / 255.0f;
    scene.points.push_back(p);
  }
  return scene;
}

double NumberOr(const json& object, const char* key, double fallback) {
  const auto it = object.find(key);
  if (it == object.end() || it->is_null()) return fallback;
  if (!it->is_number()) throw std::invalid_argument(std::string("'") + key + "' must be a number");
  return it->get<double>();
}

Scene LoadTransformsScene(const std::filesystem::path& json_path, const SceneLoadOptions& options) {
  json doc;
  try {
    doc = json::parse(ReadTextFile(json_path));
  } catch (const json::exception& e) {
    throw DataError(json_path, std::string("invalid JSON: ") + e.what());
  }
  if (!doc.is_object()) throw DataError(json_path, "top level must be an object");
  if (!doc.contains("frames") || !doc["frames"].is_array() || doc["frames"].empty())
    throw DataError(json_path, "needs a non-empty 'frames' array");
  const std::filesystem::path base = json_path.parent_path();
  const json& frames = doc["frames"];

  // Pair frames with files.
  std::vector<std::filesystem::path> paths(frames.size());
  std::optional<std::size_t> first_missing;
  for (std::size_t i = 0; i < frames.size(); ++i) {
    if (!frames[i].is_object()) throw DataError(json_path, "frame " + std::to_string(i) + " is not an object");
    const auto it = frames[i].find("file_path");
    if (it == frames[i].end() || !it->is_string())
      throw DataError(json_path, "frame " + std::to_string(i) + " has no 'file_path' string");
    std::filesystem::path p = base / it->get<std::string>();
    if (!std::filesystem::exists(p) && p.extension().empty()) p += ".png";  // NeRF-synthetic omits it
    paths[i] = p.lexically_normal();
    if (!first_missing && !std::filesystem::exists(paths[i])) first_missing = i;
  }
  FramePairing pairing = options.pairing;
  if (pairing == FramePairing::kAuto) pairing = first_missing ? FramePairing::kSortedImages : FramePairing::kFilePath;
  if (pairing == FramePairing::kSortedImages) {
    const auto sorted = SortedImages(base / "images");
    if (sorted.size() != frames.size()) {
      if (first_missing && options.require_images)
        throw DataError(json_path, "frame " + std::to_string(*first_missing) + " names '" +
                                       paths[*first_missing].string() + "', which does not exist");
      throw DataError(json_path, "sorted-image pairing needs as many images in images/ (" +
                                     std::to_string(sorted.size()) + ") as frames (" + std::to_string(frames.size()) + ")");
    }
    if (options.pairing == FramePairing::kAuto)
      LogWarn(json_path.string() + ": frame file paths do not resolve; pairing frames with images/ in sorted order");
    paths = sorted;
  }

  Scene scene;
  scene.root = base;
  const bool blender = doc.contains("camera_angle_x") && !doc.contains("fl_x");
  scene.source_format = blender ? "transforms-blender" : "transforms-nerfstudio";
  cv::Size first_size(0, 0);
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const json& frame = frames[i];
    const std::string where = "frame " + std::to_string(i) + ": ";
    View view;
    view.image_path = paths[i];
    view.name = paths[i].filename().string();
    try {
      // Per-frame keys override top-level ones (nerfstudio allows per-frame intrinsics).
      auto number = [&](const char* key, double fallback) { return NumberOr(frame, key, NumberOr(doc, key, fallback)); };
      double w = number("w", 0), h = number("h", 0);
      if (frame.contains("w") || doc.contains("w") || frame.contains("h") || doc.contains("h")) {
        if (const std::string problem = ImageSizeProblem(w, h); !problem.empty())
          throw std::invalid_argument("'w' x 'h': " + problem);
      } else {
        if (first_size.width == 0) {
          const cv::Mat probe = cv::imread(view.image_path.string(), cv::IMREAD_UNCHANGED);
          if (probe.empty()) throw DataError(view.image_path, "cannot read image (needed for its size)");
          first_size = probe.size();
        }
        w = first_size.width;
        h = first_size.height;
      }
      double fx, fy;
      const double angle_x = number("camera_angle_x", 0);
      if (number("fl_x", 0) > 0) {
        fx = number("fl_x", 0);
        fy = number("fl_y", fx);
      } else if (angle_x > 0) {
        fx = FocalFromFieldOfView(angle_x, w);
        const double angle_y = number("camera_angle_y", 0);
        fy = angle_y > 0 ? FocalFromFieldOfView(angle_y, h) : fx;
      } else {
        throw std::invalid_argument("no intrinsics: needs 'fl_x' or 'camera_angle_x'");
      }
      Camera camera = Camera::Pinhole(static_cast<int>(std::lround(w)), static_cast<int>(std::lround(h)), fx, fy,
                                      number("cx", w / 2), number("cy", h / 2));
      const double k1 = number("k1", 0), k2 = number("k2", 0), p1 = number("p1", 0), p2 = number("p2", 0);
      const double k3 = number("k3", 0), k4 = number("k4", 0);
      std::string model_name = "OPENCV";
      if (auto it = frame.find("camera_model"); it != frame.end() && it->is_string()) model_name = *it;
      else if (auto it = doc.find("camera_model"); it != doc.end() && it->is_string()) model_name = *it;
      if (model_name == "OPENCV_FISHEYE") {
        camera.model = CameraModel::kOpenCvFisheye;
        camera.params.insert(camera.params.end(), {k1, k2, k3, k4});
      } else if (k1 != 0 || k2 != 0 || p1 != 0 || p2 != 0 || k3 != 0 || k4 != 0) {
        camera.model = CameraModel::kFullOpenCv;
        camera.params.insert(camera.params.end(), {k1, k2, p1, p2, k3, k4, 0, 0});
      }
      if (const std::string problem = camera.Validate(); !problem.empty()) throw std::invalid_argument(problem);
      camera.camera_id = static_cast<std::uint32_t>(i + 1);
      view.camera = ResolveDistortion(camera, options, json_path, "undistort them with OpenCV or COLMAP", &view.distorted_camera);

      const auto it = frame.find("transform_matrix");
      if (it == frame.end() || !it->is_array() || it->size() != 4)
        throw std::invalid_argument("'transform_matrix' must be a 4x4 array");
      Eigen::Matrix4d world_from_cam_gl;
      for (int r = 0; r < 4; ++r) {
        const json& row = (*it)[r];
        if (!row.is_array() || row.size() != 4) throw std::invalid_argument("'transform_matrix' must be a 4x4 array");
        for (int c = 0; c < 4; ++c) {
          if (!row[c].is_number()) throw std::invalid_argument("'transform_matrix' holds a non-number");
          world_from_cam_gl(r, c) = row[c].get<double>();
        }
      }
      if (!world_from_cam_gl.allFinite()) throw std::invalid_argument("'transform_matrix' is not finite");
      const Eigen::Matrix3d rotation = world_from_cam_gl.topLeftCorner<3, 3>();
      if ((rotation.transpose() * rotation - Eigen::Matrix3d::Identity()).norm() > 1e-3 ||
          std::abs(rotation.determinant() - 1.0) > 1e-3 ||
          (world_from_cam_gl.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).norm() > 1e-6)
        throw std::invalid_argument("'transform_matrix' is not a rigid camera-to-world transform");
      view.cam_from_world = CamFromWorldFromGlCamToWorld(world_from_cam_gl);
    } catch (const std::invalid_argument& e) {
      throw DataError(json_path, where + e.what());
    } catch (const json::exception& e) {
      throw DataError(json_path, where + e.what());
    }
    if (options.require_images && !std::filesystem::exists(view.image_path))
      throw DataError(json_path, where + "image '" + view.image_path.string() + "' does not exist");
    scene.views.push_back(view);
  }
  return scene;
}

}  // namespace

SceneScale JudgeSceneScale(const Scene* scene, const std::string& metric_option) {
  if (metric_option == "yes") return {true, "metres, as given by --metric yes"};
  if (metric_option == "no") return {false, "not metric, as given by --metric no"};
  if (!scene) return {false, "unknown: no --scene (give --metric yes if the cloud is in metres)"};
  if (scene->source_format.rfind("transforms", 0) == 0)
    return {true, "metres, assumed for a transforms.json scene (" + scene->source_format + ")"};
  return {false, "arbitrary: a " + scene->source_format + " reconstruction has no metric scale"};
}

Scene LoadScene(const std::filesystem::path& path, const SceneLoadOptions& options) {
  if (!std::filesystem::exists(path)) throw DataError(path, "no such file or folder");
  if (std::filesystem::is_regular_file(path)) {
    if (path.extension() == ".json") return LoadTransformsScene(path, options);
    throw DataError(path, "not a scene: expected a folder or a transforms*.json file");
  }
  for (const char* name : {"transforms.json", "transforms_train.json"}) {
    if (std::filesystem::exists(path / name)) return LoadTransformsScene(path / name, options);
  }
  const std::filesystem::path model_folder = FindColmapModelFolder(path);
  if (!model_folder.empty()) return LoadColmapScene(path, model_folder, options);
  throw DataError(path, "no scene found: expected transforms.json, transforms_train.json or a COLMAP model "
                        "(cameras/images .bin or .txt, here or in sparse/0)");
}

void WriteSceneAsColmap(const Scene& scene, const std::filesystem::path& folder, bool binary) {
  ColmapModel model;
  std::uint32_t image_id = 1;
  for (const View& view : scene.views) {
    std::uint32_t camera_id = 0;
    for (const auto& [id, camera] : model.cameras) {
      if (camera.width == view.camera.width && camera.height == view.camera.height &&
          camera.params == view.camera.PinholePart().params)
        camera_id = id;
    }
    if (camera_id == 0) {
      camera_id = static_cast<std::uint32_t>(model.cameras.size() + 1);
      Camera camera = view.camera.PinholePart();
      camera.camera_id = camera_id;
      model.cameras[camera_id] = camera;
    }
    ColmapImage image;
    image.image_id = image_id;
    image.camera_id = camera_id;
    image.name = view.name;
    image.SetCamFromWorld(view.cam_from_world);
    model.images[image_id++] = image;
  }
  std::uint64_t point_id = 1;
  for (const ScenePoint& p : scene.points) {
    ColmapPoint3D point;
    point.point3D_id = point_id;
    point.xyz = p.xyz;
    for (int k = 0; k < 3; ++k)
      point.rgb[k] = static_cast<std::uint8_t>(std::clamp(std::lround(p.rgb[k] * 255.0f), 0L, 255L));
    model.points3D[point_id++] = point;
  }
  if (binary) WriteColmapModelBinary(model, folder);
  else WriteColmapModelText(model, folder);
}

void WriteSceneAsTransforms(const Scene& scene, const std::filesystem::path& json_path) {
  json doc;
  bool shared = true;
  for (const View& view : scene.views) {
    shared = shared && view.camera.width == scene.views.front().camera.width &&
             view.camera.height == scene.views.front().camera.height &&
             view.camera.params == scene.views.front().camera.params;
  }
  auto put_intrinsics = [](json& target, const Camera& c) {
    target["w"] = c.width;
    target["h"] = c.height;
    target["fl_x"] = c.fx();
    target["fl_y"] = c.fy();
    target["cx"] = c.cx();
    target["cy"] = c.cy();
  };
  if (!scene.views.empty() && shared) {
    doc["camera_model"] = "PINHOLE";
    put_intrinsics(doc, scene.views.front().camera);
  }
  json frames = json::array();
  const std::filesystem::path base = json_path.parent_path().empty() ? "." : json_path.parent_path();
  for (const View& view : scene.views) {
    json frame;
    std::error_code ec;
    std::filesystem::path relative = std::filesystem::relative(std::filesystem::absolute(view.image_path),
                                                               std::filesystem::absolute(base), ec);
    frame["file_path"] = (ec || relative.empty() ? view.image_path : relative).generic_string();
    if (!shared) put_intrinsics(frame, view.camera);
    const Eigen::Matrix4d m = GlCamToWorldFromCamFromWorld(view.cam_from_world);
    json rows = json::array();
    for (int r = 0; r < 4; ++r) rows.push_back({m(r, 0), m(r, 1), m(r, 2), m(r, 3)});
    frame["transform_matrix"] = rows;
    frames.push_back(frame);
  }
  doc["frames"] = frames;
  WriteTextAtomically(json_path, doc.dump(2) + "\n");
}

std::optional<double> FindMassKg(const std::map<std::string, double>& weights_kg, const std::string& scene_id) {
  if (auto it = weights_kg.find(scene_id); it != weights_kg.end()) return it->second;
  const std::string asin = scene_id.substr(0, scene_id.find('_'));
  if (auto it = weights_kg.find(asin); it != weights_kg.end()) return it->second;
  return std::nullopt;
}

std::optional<double> Dataset::MassKg(const std::string& scene_id) const { return FindMassKg(weights_kg, scene_id); }

Dataset LoadDataset(const std::filesystem::path& root) {
  Dataset dataset;
  dataset.root = root;
  if (!std::filesystem::is_directory(root / "scenes"))
    throw DataError(root, "not an ABO-500-layout dataset (no scenes/ folder)");
  for (const auto& entry : std::filesystem::directory_iterator(root / "scenes"))
    if (entry.is_directory()) dataset.scene_ids.push_back(entry.path().filename().string());
  std::sort(dataset.scene_ids.begin(), dataset.scene_ids.end());
  const auto weights_path = root / "filtered_product_weights.json";
  if (std::filesystem::exists(weights_path)) {
    try {
      const json weights = json::parse(ReadTextFile(weights_path));
      for (const auto& [key, value] : weights.items()) {
        if (!value.is_number() || !(value.get<double>() > 0))
          throw DataError(weights_path, "weight of '" + key + "' must be a positive number");
        dataset.weights_kg[key] = value.get<double>();
      }
    } catch (const json::exception& e) {
      throw DataError(weights_path, std::string("invalid JSON: ") + e.what());
    }
  }
  const auto splits_path = root / "splits.json";
  if (std::filesystem::exists(splits_path)) {
    try {
      const json splits = json::parse(ReadTextFile(splits_path));
      for (const auto& [key, value] : splits.items()) dataset.splits[key] = value.get<std::vector<std::string>>();
    } catch (const json::exception& e) {
      throw DataError(splits_path, std::string("invalid splits: ") + e.what());
    }
  }
  return dataset;
}

}  // namespace pugs::io
