/// \file synthetic_capture.h
/// \brief A realistic test capture made here: a textured two-part object (a cylinder with a
/// sphere on top) standing on a textured table, a printed ArUco marker (DICT_4X4_50) of known
/// side on the table beside it, a textured room behind, one sun light with cast shadows, seen
/// from a handheld-like orbit (azimuth all round, wobbling elevation and distance) by a pinhole
/// camera. Rendered by exact ray casting with 3x3 supersampling; writes the images, the true
/// object masks and the true poses. World units are metres, z up, table at z = 0.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "pugs/core/conventions.h"

namespace pugs::capture::test {

struct SyntheticCaptureOptions {
  int views = 30;
  int width = 320;
  int height = 240;
  double focal_px = 300.0;
  bool marker = true;           ///< Draw the marker on the table.
  double marker_length_m = 0.06;  ///< Side of the black square.
  int marker_id = 7;
};

struct SyntheticCapture {
  SyntheticCaptureOptions options;
  std::vector<std::string> names;  ///< view_00.png, ...
  std::vector<Rigid3d, Eigen::aligned_allocator<Rigid3d>> cam_from_world;
  double object_height_m = 0.0;    ///< Top of the sphere above the table.
};

/// \brief Renders to `out/images/*.png` (RGB), `out/gt_masks/*.png` (0/255) and
/// `out/transforms.json` (the true poses, nerfstudio form). Returns the truth.
SyntheticCapture RenderSyntheticCapture(const std::filesystem::path& out, const SyntheticCaptureOptions& options = {});

/// \brief Writes what `colmap image_undistorter --output_type COLMAP` would give for this
/// capture, from the truth: `out/images/` (copies) and `out/sparse/` (PINHOLE cameras, poses and
/// sparse points in a model frame = `scale` * R_z(`yaw`) * world + `shift`, each point observed
/// by the views that see its surface). Points: `object_points` on the object's surfaces,
/// `table_points` on the table, both with 0.3 px of pixel noise on the observations.
void WriteTruthAsColmap(const std::filesystem::path& capture_dir, const SyntheticCapture& truth,
                        const std::filesystem::path& out, double scale, double yaw, const Eigen::Vector3d& shift,
                        int object_points = 600, int table_points = 1500);

}  // namespace pugs::capture::test
