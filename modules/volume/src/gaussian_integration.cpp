#include "pugs/volume/gaussian_integration.h"

#include <pcl/kdtree/kdtree_flann.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <numbers>

#include "pugs/core/atomic_file.h"
#include "pugs/core/error.h"
#include "pugs/core/options.h"
#include "pugs/vlm/materials.h"

namespace pugs::volume {

bool GaussianIntegrationOptions::Check() const {
  PUGS_CHECK_OPTION_GE(opacity_threshold, 0.0);
  PUGS_CHECK_OPTION_LT(opacity_threshold, 1.0);
  return true;
}

MaterialCandidates LoadMaterialCandidates(const std::filesystem::path& path) {
  // The one reader of candidate materials (pugs_clip and pugs_propagate use it too); it checks
  // the ranges, the count and the pure volume.
  const vlm::MaterialsAnswer answer = vlm::ReadMaterialsAnswer(path);
  MaterialCandidates out;
  for (const vlm::Material& m : answer.materials) {
    out.names.push_back(m.name);
    out.density_kg_m3.push_back(Interval{m.density_kg_m3.low, m.density_kg_m3.high});
    out.thickness_m.push_back(m.thickness_m
                                  ? std::optional<Interval>(Interval{m.thickness_m->low, m.thickness_m->high})
                                  : std::nullopt);
  }
  out.pure_volume_m3 = answer.pure_volume_m3;
  out.description = answer.description;
  return out;
}

bool MaterialCandidates::HasAllThicknesses() const {
  return !thickness_m.empty() &&
         std::all_of(thickness_m.begin(), thickness_m.end(), [](const auto& t) { return t.has_value(); });
}

double GaussianVolumeWeight(const GaussianPoint& point) {
  const Eigen::Vector3f s = ActivatedScales(point);
  return 4.0 / 3.0 * std::numbers::pi * double(s[0]) * s[1] * s[2] * ActivatedOpacity(point) *
         kOneSigmaMass * kOneSigmaMass * kOneSigmaMass;
}

GaussianCloud OpaqueGaussians(const GaussianCloud& cloud, double opacity_threshold) {
  GaussianCloud out;
  for (const auto& p : cloud)
    if (ActivatedOpacity(p) > opacity_threshold && IsFinite(p)) out.push_back(p);
  return out;
}

namespace {
double ProbabilitySum(const GaussianPoint& p, int from = 0) {
  double sum = 0.0;
  for (int k = from; k < kMaxMaterials; ++k) sum += p.mat_prob[k];
  return sum;
}
}  // namespace

GaussianIntegral IntegrateGaussians(const GaussianCloud& cloud, const GaussianIntegrationOptions& options,
                                    const MaterialCandidates* materials,
                                    const std::filesystem::path& cloud_name) {
  CheckOptions(options);
  GaussianIntegral out;
  out.total_count = cloud.size();
  const GaussianCloud opaque = OpaqueGaussians(cloud, options.opacity_threshold);
  out.opaque_count = opaque.size();
  if (opaque.empty())
    throw DataError(cloud_name, "no Gaussian has opacity above " + std::to_string(options.opacity_threshold) +
                                    " (of " + std::to_string(cloud.size()) + "); nothing to integrate");
  std::size_t without_probabilities = 0, without_density = 0, beyond_candidates = 0;
  const int candidates = materials ? static_cast<int>(materials->names.size()) : 0;
  for (const auto& p : opaque) {
    if (!(ProbabilitySum(p) > 0.0)) ++without_probabilities;
    if (!(p.density[0] > 0.0f) || !(p.density[1] >= p.density[0])) ++without_density;
    if (materials && ProbabilitySum(p, candidates) > 1e-6) ++beyond_candidates;
  }
  if (materials) {
    if (without_probabilities > 0)
      throw DataError(cloud_name, std::to_string(without_probabilities) + " of " + std::to_string(opaque.size()) +
                                      " opaque Gaussians carry no material probabilities (mat_prob all zero); "
                                      "a mass needs the propagated probabilities (run pugs_propagate first)");
    if (beyond_candidates > 0)
      throw DataError(cloud_name, std::to_string(beyond_candidates) + " opaque Gaussians have probability on "
                                      "mat_prob slots beyond the " + std::to_string(candidates) +
                                      " candidate materials");
    out.density_source = DensitySource::kProbabilities;
    out.material_volume_fraction.assign(candidates, 0.0);
  } else if (without_density == 0) {
    out.density_source = DensitySource::kDensityField;
  }
  for (const auto& p : opaque) {
    const double v = GaussianVolumeWeight(p);
    out.volume_sum_m3 += v;
    if (out.density_source == DensitySource::kProbabilities) {
      // Probabilities, not an argmax, weight the ranges (reference code, section 1.8).
      for (int k = 0; k < candidates; ++k) {
        out.weighted_mass_kg.low += v * p.mat_prob[k] * materials->density_kg_m3[k].low;
        out.weighted_mass_kg.high += v * p.mat_prob[k] * materials->density_kg_m3[k].high;
        out.material_volume_fraction[k] += v * p.mat_prob[k];
      }
    } else if (out.density_source == DensitySource::kDensityField) {
      out.weighted_mass_kg.low += v * p.density[0];
      out.weighted_mass_kg.high += v * p.density[1];
    }
  }
  if (out.density_source != DensitySource::kNone) {
    out.mean_density_kg_m3 = out.weighted_mass_kg.Scaled(1.0 / out.volume_sum_m3);
    for (double& f : out.material_volume_fraction) f /= out.volume_sum_m3;
  }
  return out;
}

namespace {

// The Gaussians that carry probabilities (over the first `material_count` slots) in a k-d
// tree, built once for any number of queries.
class NearestMaterialLabeller {
 public:
  NearestMaterialLabeller(const GaussianCloud& cloud, std::size_t material_count)
      : count_(std::min<std::size_t>(material_count, kMaxMaterials)),
        labelled_(std::make_shared<GaussianCloud>()) {
    for (const auto& p : cloud) {
      float sum = 0.0f;
      for (std::size_t k = 0; k < count_; ++k) sum += p.mat_prob[k];
      if (sum > 0.0f) labelled_->push_back(p);
    }
    if (!labelled_->empty()) tree_.setInputCloud(labelled_);
  }
  bool empty() const { return labelled_->empty(); }
  // The nearest labelled Gaussian's probabilities, normalised; all zero if none is found.
  std::array<double, kMaxMaterials> At(const Eigen::Vector3f& point) const {
    std::array<double, kMaxMaterials> out{};
    GaussianPoint query;
    query.x = point.x(), query.y = point.y(), query.z = point.z();
    pcl::Indices index(1);
    std::vector<float> distance(1);
    if (tree_.nearestKSearch(query, 1, index, distance) < 1) return out;
    const GaussianPoint& p = (*labelled_)[index[0]];
    double sum = 0.0;
    for (std::size_t k = 0; k < count_; ++k) sum += p.mat_prob[k];
    for (std::size_t k = 0; k < count_; ++k) out[k] = p.mat_prob[k] / sum;
    return out;
  }

 private:
  std::size_t count_;
  std::shared_ptr<GaussianCloud> labelled_;
  pcl::KdTreeFLANN<GaussianPoint> tree_;
};

}  // namespace

std::vector<std::array<double, kMaxMaterials>> NearestMaterialProbabilities(
    const std::vector<Eigen::Vector3f>& points, const GaussianCloud& cloud, std::size_t material_count) {
  std::vector<std::array<double, kMaxMaterials>> out;
  const NearestMaterialLabeller labeller(cloud, material_count);
  if (labeller.empty() || points.empty()) return out;
  out.reserve(points.size());
  for (const auto& point : points) out.push_back(labeller.At(point));
  return out;
}

std::optional<SurfaceThicknessDensity> SurfaceThicknessWeightedDensity(
    const std::vector<Eigen::Vector3f>& surface_voxels, const GaussianCloud& cloud,
    const MaterialCandidates& materials, double voxel_size_m,
    const std::vector<Eigen::Vector3f>* enclosed_voxels, double enclosed_voxel_volume_m3) {
  if (surface_voxels.empty() || !materials.HasAllThicknesses() || materials.names.empty())
    return std::nullopt;
  const std::size_t k_count = materials.names.size();
  const NearestMaterialLabeller labeller(cloud, k_count);
  if (labeller.empty()) return std::nullopt;
  // The voxel face area h^2 is common to all materials; without a voxel size it is left out.
  const double face_m2 = voxel_size_m > 0.0 ? voxel_size_m * voxel_size_m : 1.0;
  std::vector<double> weight(k_count, 0.0);
  for (const auto& voxel : surface_voxels) {
    const auto p = labeller.At(voxel);
    for (std::size_t k = 0; k < k_count; ++k) weight[k] += p[k] * face_m2 * materials.thickness_m[k]->Mid();
  }
  SurfaceThicknessDensity out;
  out.surface_voxels = surface_voxels.size();
  const bool bound = voxel_size_m > 0.0 && enclosed_voxels != nullptr && !enclosed_voxels->empty() &&
                     enclosed_voxel_volume_m3 > 0.0;
  if (bound) {
    out.plate_volume_m3 = weight;
    out.solid_volume_m3.assign(k_count, 0.0);
    for (const auto& voxel : *enclosed_voxels) {
      const auto p = labeller.At(voxel);
      for (std::size_t k = 0; k < k_count; ++k) out.solid_volume_m3[k] += p[k] * enclosed_voxel_volume_m3;
    }
    for (std::size_t k = 0; k < k_count; ++k) {
      out.bounded_by_solid.push_back(out.solid_volume_m3[k] < weight[k]);
      weight[k] = std::min(weight[k], out.solid_volume_m3[k]);
    }
  }
  double total = 0.0;
  for (const double w : weight) total += w;
  if (!(total > 0.0)) return std::nullopt;
  for (std::size_t k = 0; k < k_count; ++k) {
    out.fraction.push_back(weight[k] / total);
    out.mean_density_kg_m3.low += weight[k] / total * materials.density_kg_m3[k].low;
    out.mean_density_kg_m3.high += weight[k] / total * materials.density_kg_m3[k].high;
  }
  return out;
}

}  // namespace pugs::volume
