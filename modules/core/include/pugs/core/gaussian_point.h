/// \file gaussian_point.h
/// \brief pugs::GaussianPoint, the PCL point type of a 3D Gaussian with its physics.
///
/// Values are stored exactly as the de facto 3DGS PLY stores them (logit opacity, log scale,
/// unnormalised w,x,y,z quaternion, SH coefficients), so PLY -> PCD -> PLY is bit-exact; the
/// activated values come from the accessors below. PCL registers at most 20 fields per point
/// type, so coefficients are grouped into array fields (one PCD field with COUNT n); our PLY
/// reader and writer map them to the `f_dc_*`, `f_rest_*`, `scale_*`, `rot_*` names.
///
/// | field       | PCD COUNT | unit / storage                                                       |
/// |-------------|-----------|----------------------------------------------------------------------|
/// | x y z       | 1 each    | centre, metres (scene units), world frame                            |
/// | normal_x..z | 1 each    | optional unit normal, world frame (0,0,0 = none; PLY nx ny nz)       |
/// | f_dc        | 3         | SH degree-0 coefficient per RGB channel; rgb = 0.5 + C0 * f_dc       |
/// | f_rest      | 45        | SH degrees 1-3, channel-major: f_rest[c*15 + k-1], k = 1..15         |
/// | opacity     | 1         | logit of the opacity (opacity = sigmoid(value))                      |
/// | scale       | 3         | log of the standard deviation along each local axis                  |
/// | rot         | 4         | quaternion w,x,y,z (world_from_local), unnormalised                  |
/// | feat        | 32        | region feature (contrastive, not normalised); 0 = not trained        |
/// | material    | 1 (U32)   | index of the most probable candidate material; kNoMaterial = none    |
/// | mat_prob    | 8         | probability of each candidate material (index as in materials.json)  |
/// | density     | 2         | mass density [low, high], kg/m^3; 0 = unknown                        |
/// | young       | 2         | Young's modulus [low, high], GPa; 0 = unknown                        |
/// | hardness    | 2         | Shore hardness [low, high] on one scale: A, with D values + 100      |
/// | friction    | 2         | kinetic friction coefficient [low, high]; 0 = unknown                |
///
/// Precompiled for GaussianPoint in pugs::core (include the ordinary PCL headers, do not define
/// PCL_NO_PRECOMPILE): VoxelGrid, UniformSampling, StatisticalOutlierRemoval, ExtractIndices,
/// CropBox, KdTreeFLANN, search::KdTree, search::OrganizedNeighbor, removeNaNFromPointCloud.
/// Never use VoxelGrid with setDownsampleAllData(true) on Gaussians: it averages only
/// xyz/normal/rgb/intensity/label and zeroes every other field.
#pragma once

#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/register_point_struct.h>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <cmath>
#include <cstdint>
#include <limits>

// Debian's PCL is built with 16-byte Eigen alignment; a TU compiled for AVX/AVX-512 without
// EIGEN_MAX_ALIGN_BYTES=16 would silently disagree with it on object layouts.
static_assert(EIGEN_MAX_STATIC_ALIGN_BYTES <= 16,
              "Eigen alignment must stay 16 bytes to match Debian's PCL (see deps.md section 10)");

namespace pugs {

inline constexpr int kShRestCoefficients = 15;  ///< SH coefficients per channel beyond DC.
inline constexpr int kFeatureDim = 32;          ///< Region feature dimension (reference: 32).
inline constexpr int kMaxMaterials = 8;         ///< Candidate materials a point can hold.
inline constexpr std::uint32_t kNoMaterial = std::numeric_limits<std::uint32_t>::max();
inline constexpr double kShC0 = 0.28209479177387814;  ///< Real SH band-0 constant.

struct EIGEN_ALIGN16 GaussianPoint {
  PCL_ADD_POINT4D;   // x, y, z (+ padding)
  PCL_ADD_NORMAL4D;  // normal_x, normal_y, normal_z (+ padding)
  float f_dc[3];
  float f_rest[3 * kShRestCoefficients];
  float opacity;
  float scale[3];
  float rot[4];
  float feat[kFeatureDim];
  std::uint32_t material;
  float mat_prob[kMaxMaterials];
  float density[2];
  float young[2];
  float hardness[2];
  float friction[2];

  /// \brief A valid, isotropic, fully transparent-free default: identity rotation,
  /// unit scale (log 0), opacity 0.5 (logit 0), grey, no normal, no material.
  GaussianPoint();
  PCL_MAKE_ALIGNED_OPERATOR_NEW
};

using GaussianCloud = pcl::PointCloud<GaussianPoint>;

/// \name Activated accessors (storage -> physical value) and their inverses.
/// @{
inline float Sigmoid(float v) { return 1.0f / (1.0f + std::exp(-v)); }
inline float Logit(float p) { return std::log(p / (1.0f - p)); }
inline float ActivatedOpacity(const GaussianPoint& p) { return Sigmoid(p.opacity); }
inline Eigen::Vector3f ActivatedScales(const GaussianPoint& p) {
  return {std::exp(p.scale[0]), std::exp(p.scale[1]), std::exp(p.scale[2])};
}
/// \brief Normalised rotation world_from_local (identity if the stored quaternion is zero).
Eigen::Quaternionf UnitRotation(const GaussianPoint& p);
/// \brief World-frame covariance R diag(s^2) R^T.
Eigen::Matrix3f Covariance(const GaussianPoint& p);
/// \brief Base colour (view-independent part): 0.5 + C0 * f_dc, not clamped.
Eigen::Vector3f DcColour(const GaussianPoint& p);
/// \brief Sets f_dc so that DcColour() returns `rgb`.
void SetDcColour(GaussianPoint& p, const Eigen::Vector3f& rgb);
/// \brief Stores activated values (opacity in (0,1), positive scales) in storage form.
void SetActivated(GaussianPoint& p, float opacity, const Eigen::Vector3f& scales,
                  const Eigen::Quaternionf& world_from_local);
/// \brief Highest SH degree (0-3) with a non-zero rest coefficient anywhere in the cloud.
int UsedShDegree(const GaussianCloud& cloud);
/// \brief True if position, scale, rotation and opacity are all finite.
bool IsFinite(const GaussianPoint& p);
/// @}

}  // namespace pugs

// Field names equal the PCD FIELDS; arrays are one field each (PCL's 20-field limit).
POINT_CLOUD_REGISTER_POINT_STRUCT(
    pugs::GaussianPoint,
    (float, x, x)(float, y, y)(float, z, z)(float, normal_x, normal_x)(float, normal_y, normal_y)(
        float, normal_z, normal_z)(float[3], f_dc, f_dc)(float[45], f_rest, f_rest)(
        float, opacity, opacity)(float[3], scale, scale)(float[4], rot, rot)(
        float[32], feat, feat)(std::uint32_t, material, material)(float[8], mat_prob, mat_prob)(
        float[2], density, density)(float[2], young, young)(float[2], hardness, hardness)(
        float[2], friction, friction))
