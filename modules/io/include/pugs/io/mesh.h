/// \file mesh.h
/// \brief Triangle meshes from PLY (vertex x y z, face vertex_indices, optional per-face
/// part_id), as the samples ship them; used by ground-truth checks (volumes, Chamfer distance,
/// the ground-truth part of a point by its nearest triangle).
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

/// \brief Closest point of triangle (a, b, c) to p (exact; Ericson, Real-Time Collision
/// Detection 5.1.5). Degenerate triangles are handled (the closest point of the segment).
Eigen::Vector3d ClosestPointOnTriangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                       const Eigen::Vector3d& b, const Eigen::Vector3d& c);

/// \brief Exact nearest-triangle queries on a mesh through a bounding-volume hierarchy
/// (median split on triangle centroids, branch and bound on box distances). Build once,
/// query from any number of threads.
class TriangleMeshIndex {
 public:
  /// \brief Indexes `mesh` (which must outlive the index). Throws DataError for an empty mesh.
  explicit TriangleMeshIndex(const TriangleMesh& mesh);
  /// \brief Index of the triangle nearest to `p` (ties: the lower index) and, optionally,
  /// the squared distance to it.
  int Nearest(const Eigen::Vector3d& p, double* squared_distance = nullptr) const;

 private:
  struct Node {
    Eigen::Vector3d lo, hi;
    int first = 0, count = 0;  ///< Leaf: triangles order_[first, first + count).
    int left = -1, right = -1;
  };
  int Build(int first, int count, std::vector<Eigen::Vector3d, Eigen::aligned_allocator<Eigen::Vector3d>>& centroids);
  const TriangleMesh& mesh_;
  std::vector<int> order_;
  std::vector<Node, Eigen::aligned_allocator<Node>> nodes_;
};

/// \brief Ground-truth part of each point: the `part_id` of its nearest triangle (exact
/// point-triangle distance). Used to label reconstructed Gaussians by the mesh they came from.
std::vector<int> NearestTriangleParts(const TriangleMesh& mesh,
                                      const std::vector<Eigen::Vector3d, Eigen::aligned_allocator<Eigen::Vector3d>>& points);

}  // namespace pugs::io
