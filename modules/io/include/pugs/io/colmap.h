/// \file colmap.h
/// \brief COLMAP sparse models (`cameras`, `images`, `points3D` as .bin or .txt), byte for
/// byte as colmap/colmap `doc/format.rst` describes them. Poses are cam_from_world.
#pragma once

#include <Eigen/Core>
#include <Eigen/StdVector>
#include <cstdint>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "pugs/core/conventions.h"
#include "pugs/io/camera.h"

namespace pugs::io {

inline constexpr std::uint64_t kInvalidPoint3DId = std::numeric_limits<std::uint64_t>::max();

struct ColmapImage {
  std::uint32_t image_id = 0;
  std::uint32_t camera_id = 0;
  std::string name;  ///< Path relative to the image folder.
  /// cam_from_world as stored (Hamilton quaternion w,x,y,z and translation), kept verbatim so
  /// that bin <-> txt conversions are bit-exact.
  Eigen::Vector4d cam_from_world_qvec = Eigen::Vector4d(1, 0, 0, 0);
  Eigen::Vector3d cam_from_world_tvec = Eigen::Vector3d::Zero();
  Rigid3d CamFromWorld() const { return CamFromWorldFromColmap(cam_from_world_qvec, cam_from_world_tvec); }
  void SetCamFromWorld(const Rigid3d& cam_from_world) {
    ColmapFromCamFromWorld(cam_from_world, &cam_from_world_qvec, &cam_from_world_tvec);
  }
  std::vector<Eigen::Vector2d, Eigen::aligned_allocator<Eigen::Vector2d>> points2D;
  std::vector<std::uint64_t> point3D_ids;  ///< Per 2D point; kInvalidPoint3DId (-1) = none.
  EIGEN_MAKE_ALIGNED_OPERATOR_NEW
};

struct ColmapTrackElement {
  std::uint32_t image_id = 0;
  std::uint32_t point2D_idx = 0;
};

struct ColmapPoint3D {
  std::uint64_t point3D_id = 0;
  Eigen::Vector3d xyz = Eigen::Vector3d::Zero();
  std::uint8_t rgb[3] = {0, 0, 0};
  double error = -1.0;
  std::vector<ColmapTrackElement> track;
};

struct ColmapModel {
  std::map<std::uint32_t, Camera> cameras;
  std::map<std::uint32_t, ColmapImage> images;
  std::map<std::uint64_t, ColmapPoint3D> points3D;
};

/// \brief Reads a model folder, preferring .bin over .txt when both exist (as COLMAP does).
/// Throws DataError naming the file on any malformed record or dangling camera id.
ColmapModel ReadColmapModel(const std::filesystem::path& folder);
ColmapModel ReadColmapModelBinary(const std::filesystem::path& folder);
ColmapModel ReadColmapModelText(const std::filesystem::path& folder);

/// \brief Writes the three files, the folder as a whole (core's WriteFolderAtomically): after a
/// kill `folder` holds the previous model or the new one, never files of both. A model of the
/// other encoding in `folder` is replaced with it; other files there are kept; a subfolder
/// there is refused (DataError).
void WriteColmapModelBinary(const ColmapModel& model, const std::filesystem::path& folder);
void WriteColmapModelText(const ColmapModel& model, const std::filesystem::path& folder);

/// \brief The folder holding the model inside a COLMAP project or scene folder:
/// `<dir>` itself, `<dir>/sparse/0`, `<dir>/sparse` or `<dir>/colmap/sparse/0`; empty if none.
std::filesystem::path FindColmapModelFolder(const std::filesystem::path& dir);

}  // namespace pugs::io
