/// \file scene.h
/// \brief A scene: posed, calibrated views of one object, loaded from a COLMAP model or a
/// `transforms.json` (Blender `camera_angle_x` form or nerfstudio/ABO `fl_x, fl_y, cx, cy, w, h`
/// form, per-frame intrinsics allowed), plus an ABO-500-layout dataset of such scenes.
/// Everything inside is in the internal convention of pugs/core/conventions.h.
#pragma once

#include <Eigen/Core>
#include <Eigen/StdVector>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "pugs/core/conventions.h"
#include "pugs/io/camera.h"

namespace pugs::io {

struct View {
  std::string name;                  ///< Image file name (unique within the scene).
  std::filesystem::path image_path;  ///< Absolute or scene-relative path of the image.
  /// The camera the pipeline uses: always pinhole. For distorted inputs the image is
  /// undistorted on load (LoadViewImage) to this camera.
  Camera camera;
  /// The camera the image was taken with, when it differs from `camera` (distortion).
  std::optional<Camera> distorted_camera;
  Rigid3d cam_from_world = Rigid3d::Identity();
  EIGEN_MAKE_ALIGNED_OPERATOR_NEW
};

struct ScenePoint {
  Eigen::Vector3d xyz = Eigen::Vector3d::Zero();
  Eigen::Vector3f rgb = Eigen::Vector3f::Zero();  ///< [0, 1]
  EIGEN_MAKE_ALIGNED_OPERATOR_NEW
};

struct Scene {
  std::filesystem::path root;  ///< Folder the scene was loaded from.
  std::string source_format;   ///< "colmap-bin", "colmap-txt", "transforms-blender", "transforms-nerfstudio".
  std::vector<View, Eigen::aligned_allocator<View>> views;
  std::vector<ScenePoint, Eigen::aligned_allocator<ScenePoint>> points;  ///< Sparse points, if any.
};

/// \brief How distorted COLMAP cameras are handled.
enum class DistortionPolicy {
  kUndistort,  ///< Undistort images with OpenCV on load (models OpenCV represents).
  kRefuse,     ///< Refuse with the `colmap image_undistorter` command to run.
};

/// \brief How transforms.json frames are paired with image files.
enum class FramePairing {
  kAuto,          ///< By file_path when every frame's file exists, else kSortedImages.
  kFilePath,      ///< By each frame's file_path (extension .png added if missing).
  kSortedImages,  ///< i-th frame with i-th file of images/ in sorted order (reference code).
};

struct SceneLoadOptions {
  DistortionPolicy distortion = DistortionPolicy::kUndistort;
  FramePairing pairing = FramePairing::kAuto;
  /// Image folder for COLMAP models, relative to the scene folder ("" = auto: `images/`).
  std::string image_folder;
  /// Check that every image file exists (cheap; disable only for header-only inspection).
  bool require_images = true;
  bool Check() const { return true; }
};

/// \brief Loads a scene from a folder (COLMAP project/model folder or a folder with
/// transforms.json / transforms_train.json) or a transforms*.json file. Throws DataError.
Scene LoadScene(const std::filesystem::path& path, const SceneLoadOptions& options = {});

/// \brief Whether a scene's lengths are metres, and how that was judged (for people).
struct SceneScale {
  bool metric = false;
  std::string basis;
};

/// \brief Judges the units of a scene (null: none given): `metric_option` "yes" / "no" is the
/// user's word; "auto" takes a transforms.json scene (synthetic, ABO, pugs captures) as metres
/// and a COLMAP model's scale as arbitrary.
SceneScale JudgeSceneScale(const Scene* scene, const std::string& metric_option = "auto");

/// \brief Writes the scene's cameras as a COLMAP model (PINHOLE cameras, one per distinct
/// intrinsics; sparse points if the scene has them).
void WriteSceneAsColmap(const Scene& scene, const std::filesystem::path& folder, bool binary);

/// \brief Writes the scene as a nerfstudio-form transforms.json (camera-to-world, OpenGL
/// axes), file paths relative to the json's folder.
void WriteSceneAsTransforms(const Scene& scene, const std::filesystem::path& json_path);

/// \brief An ABO-500-layout dataset: `scenes/<id>/` folders, `filtered_product_weights.json`
/// ({id: kg}) and `splits.json` ({"train": [...], "val": [...], "test": [...]}).
struct Dataset {
  std::filesystem::path root;
  std::vector<std::string> scene_ids;          ///< Sorted.
  std::map<std::string, double> weights_kg;    ///< As read (keys are ASINs or scene ids).
  std::map<std::string, std::vector<std::string>> splits;

  std::filesystem::path SceneFolder(const std::string& id) const { return root / "scenes" / id; }
  /// \brief Ground-truth mass of a scene: by the whole id, else (ABO-500) by the part
  /// before the first '_', as the reference evaluation does.
  std::optional<double> MassKg(const std::string& scene_id) const;
};

/// \brief A scene's mass in `weights_kg` ({id or ASIN: kg}): by the whole id, else by the part
/// before the first '_' (the ABO-500 ASIN), as the reference evaluation looks it up.
std::optional<double> FindMassKg(const std::map<std::string, double>& weights_kg, const std::string& scene_id);

/// \brief Loads a dataset root (with a `scenes/` folder). Throws DataError.
Dataset LoadDataset(const std::filesystem::path& root);

}  // namespace pugs::io
