/// \file material_map.h
/// \brief Pictures of a material segmentation: the Gaussians rendered by our rasterizer with
/// one flat colour per material, and a legend, so a person can check the assignment.
#pragma once

#include <Eigen/Core>
#include <Eigen/StdVector>

#include <string>
#include <vector>

#include "pugs/core/conventions.h"
#include "pugs/core/gaussian_point.h"
#include "pugs/io/camera.h"
#include "pugs/io/image.h"

namespace pugs::filters {

/// \brief Colour of material `index` (a fixed palette of kMaxMaterials well-separated colours,
/// RGB in [0, 1]); kNoMaterial and out-of-range indices are grey.
Eigen::Vector3f MaterialColour(std::uint32_t index);

/// \brief One legend row.
struct LegendEntry {
  std::string name;
  double share = 0.0;  ///< Fraction of the assigned Gaussians, shown as a percentage.
  bool tied = false;   ///< The row of the tied Gaussians (grey), not material r.
};

/// \brief Renders the Gaussians that have a material (material != kNoMaterial), each in its
/// material's colour (SH degree 0, real opacity and shape), over a white background, and
/// appends a legend panel on the right: row r in material r's colour, a `tied` row in grey.
/// Gaussians whose material is tied (MaterialIsTied) are drawn grey: no material won there.
/// Throws DataError for a non-pinhole camera.
io::Image RenderMaterialMap(const GaussianCloud& cloud, const io::Camera& camera, const Rigid3d& cam_from_world,
                            const std::vector<LegendEntry>& legend, int threads = 0);

/// \brief A camera and pose.
struct PosedCamera {
  std::string name;
  io::Camera camera;
  Rigid3d cam_from_world = Rigid3d::Identity();
  EIGEN_MAKE_ALIGNED_OPERATOR_NEW
};

/// \brief `count` cameras on a circle around the robust centre of the cloud, 25 degrees above
/// the horizontal plane of world axis `up` (0 x, 1 y, 2 z), looking at the centre from 1.6
/// robust diagonals away, `size` x `size` pixels, 40 degree field of view; names "orbit_NN".
std::vector<PosedCamera, Eigen::aligned_allocator<PosedCamera>> OrbitCameras(const GaussianCloud& cloud, int count,
                                                                            int size = 384, int up = 2);

}  // namespace pugs::filters
