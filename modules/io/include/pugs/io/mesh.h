/// \file mesh.h
/// \brief Triangle meshes from PLY (vertex x y z, face vertex_indices, optional per-face
/// part_id), as the samples ship them; used by ground-truth checks (volumes, Chamfer distance).
#pragma once

#include <Eigen/Core>
#include <Eigen/StdVector>
#include <filesystem>
#include <vector>

namespace pugs::io {

struct TriangleMesh {
  std::vector<Eigen::Vector3d, Eigen::aligned_allocator<Eigen::Vector3d>> vertices;
  std::vector<Eigen::Vector3i, Eigen::aligned_allocator<Eigen::Vector3i>> triangles;
  std::vector<int> triangle_parts;  ///< Per triangle; 0 when the file has no part_id.
};

/// \brief Loads a PLY mesh (ascii or binary); polygons are fan-triangulated. Throws DataError
/// for a malformed file or a face index out of range.
TriangleMesh LoadTriangleMesh(const std::filesystem::path& path);

/// \brief Signed volume enclosed by the triangles of one part (-1 = all), by the divergence
/// theorem; positive for outward-oriented closed surfaces.
double SignedVolume(const TriangleMesh& mesh, int part = -1);

}  // namespace pugs::io
