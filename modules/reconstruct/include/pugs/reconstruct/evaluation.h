/// \file evaluation.h
/// \brief Quality measures of a reconstruction: PSNR of renders, depth and normal errors
/// against ground-truth maps, and the Chamfer distance between Gaussian centres and a mesh.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "pugs/io/mesh.h"
#include "pugs/raster/types.h"

namespace pugs::reconstruct {

/// \brief PSNR in dB of x (clamped to [0, 1]) against y over n values (3DGS: 20 log10(1/rmse)).
double Psnr(const float* x, const float* y, size_t n);

/// \brief Depth and normal errors on the pixels where the ground truth has depth (> 0) and the
/// render has alpha > 0.5: rendered depth is normalised by alpha, the normal renormalised.
struct GeometryErrors {
  double depth_abs_m = 0;   ///< Mean |depth - gt| (scene units).
  double normal_deg = 0;    ///< Mean angle between rendered and ground-truth normals.
  size_t pixels = 0;        ///< Pixels compared.
  size_t gt_pixels = 0;     ///< Pixels with ground-truth depth.
};
/// \brief gt_depth: 1 plane (0 = background); gt_normal: 3 planes, unit camera-space normals.
GeometryErrors CompareGeometry(const raster::RenderImages& render, const std::vector<float>& gt_depth,
                               const std::vector<float>& gt_normal);

/// \brief Distances between points and a mesh surface (sampled with `samples` area-weighted
/// points): mean point-to-surface, mean surface-to-point and their average (the Chamfer
/// distance), in scene units.
struct ChamferResult {
  double points_to_mesh = 0, mesh_to_points = 0, chamfer = 0;
  size_t num_points = 0;
};
ChamferResult ChamferToMesh(const std::vector<float>& xyz, const io::TriangleMesh& mesh,
                            size_t samples = 200000, uint64_t seed = 0);

}  // namespace pugs::reconstruct
