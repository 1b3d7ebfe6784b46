/// \file material_propagation.h
/// \brief MaterialPropagation: material probabilities from labelled source points to every
/// target Gaussian, and the property ranges they imply.
///
/// Methods (`PropagationMethod`):
/// - kSoftmax (reference code, `PUGS:predict_property.py`): P_x = sum_s softmax_s(<f_x, f_s> / T) P_s
///   over the 32-d region features f (dot products, not cosines), T = 0.1 by default.
/// - kArgmax (the paper's equation): P_x = P_s* with s* = argmax_s <f_x, f_s>.
/// - kKnn (NeRF2Physics): P_x = mean of P_s over the k nearest sources in xyz (k = 1 by default),
///   via pcl::KdTreeFLANN.
/// - kLocal (ours): the softmax of kSoftmax restricted to the `local_k` nearest featured sources
///   in xyz (8 by default): position says which parts are near, the region feature says which
///   of them the Gaussian belongs to. A global feature match can pick a far source whose feature
///   happens to look alike (a floater's), a purely spatial one crosses part boundaries.
///
/// Targets are the input points (or setIndices) whose activated opacity is above the opacity
/// threshold (reference: 0.95). The output is the whole input cloud, in input order: targets
/// get mat_prob, material (argmax index) and the property ranges (material_fields.h); every
/// other point gets kNoMaterial, zero probabilities and zero (unknown) ranges.
///
/// Sources: points with mat_prob filled (pugs_clip). Sources whose probabilities are not
/// finite, negative or sum to zero are unlabelled and ignored. For the feature methods, a source
/// whose feature is not finite or is all zero is ignored too; a target whose feature is not
/// finite or all zero falls back to 1-NN in xyz (counted; the reference falls back to 1-NN for
/// *all* targets as soon as one source feature is NaN). Throws pugs::DataError when no usable
/// source remains, when no source (or no target) has a region feature at all under a feature
/// method, or when the materials are not 1..8; pugs::OptionError for bad options.
#pragma once

#include <pcl/filters/filter.h>

#include <cmath>
#include <string>
#include <vector>

#include "pugs/core/gaussian_point.h"
#include "pugs/core/options.h"
#include "pugs/vlm/materials.h"

namespace pugs::filters {

enum class PropagationMethod { kSoftmax, kArgmax, kKnn, kLocal };
const char* PropagationMethodName(PropagationMethod method);  ///< "softmax", "argmax", "knn", "local".
bool ParsePropagationMethod(const std::string& name, PropagationMethod* method);

struct PropagationOptions {
  PropagationMethod method = PropagationMethod::kSoftmax;
  double temperature = 0.1;        ///< Softmax temperature on feature dot products.
  double opacity_threshold = 0.95; ///< Targets: activated opacity strictly above this.
  int knn_k = 1;                   ///< Neighbours averaged by kKnn (NeRF2Physics: 1).
  int local_k = 8;                 ///< kLocal: nearest featured sources the softmax runs over.

  bool Check() const {
    PUGS_CHECK_OPTION_GT(temperature, 0.0);
    PUGS_CHECK_OPTION(std::isfinite(temperature), "temperature must be finite");
    PUGS_CHECK_OPTION_GE(opacity_threshold, 0.0);
    PUGS_CHECK_OPTION_LT(opacity_threshold, 1.0);
    PUGS_CHECK_OPTION_GE(knn_k, 1);
    PUGS_CHECK_OPTION_GE(local_k, 1);
    return true;
  }
};

/// \brief Counters of the last filter() call.
struct PropagationStats {
  std::size_t targets = 0;             ///< Points that received probabilities.
  std::size_t non_targets = 0;         ///< Points below the opacity threshold (cleared).
  std::size_t sources_used = 0;        ///< Labelled sources the method used.
  std::size_t sources_unlabelled = 0;  ///< Sources without valid probabilities (ignored).
  std::size_t sources_bad_feature = 0; ///< Labelled sources without a usable feature (ignored).
  std::size_t knn_fallback_targets = 0;///< Targets without a usable feature that got 1-NN.
};

class MaterialPropagation : public pcl::Filter<GaussianPoint> {
 public:
  MaterialPropagation() { filter_name_ = "MaterialPropagation"; }

  void setOptions(const PropagationOptions& options) { options_ = options; }
  const PropagationOptions& getOptions() const { return options_; }
  void setMethod(PropagationMethod method) { options_.method = method; }
  void setTemperature(double temperature) { options_.temperature = temperature; }
  void setOpacityThreshold(double threshold) { options_.opacity_threshold = threshold; }
  void setKnnK(int k) { options_.knn_k = k; }
  void setLocalNeighbours(int k) { options_.local_k = k; }
  /// \brief Labelled source points (mat_prob; feat for the feature methods).
  void setSources(const GaussianCloud::ConstPtr& sources) { sources_ = sources; }
  /// \brief The candidate materials, in materials.json order (index = mat_prob index).
  void setMaterials(const std::vector<vlm::Material>& materials) { materials_ = materials; }

  const PropagationStats& getStats() const { return stats_; }
  /// \brief Input indices of the targets of the last filter() call.
  const pcl::Indices& getTargetIndices() const { return target_indices_; }

 protected:
  void applyFilter(GaussianCloud& output) override;

 private:
  PropagationOptions options_;
  GaussianCloud::ConstPtr sources_;
  std::vector<vlm::Material> materials_;
  PropagationStats stats_;
  pcl::Indices target_indices_;
};

/// \brief Softmax of `logits / temperature` (numerically stable: the maximum is subtracted
/// first, so huge logits or tiny temperatures do not overflow); NaN logits are refused with
/// std::invalid_argument. Exposed for tests and for the clip stage.
std::vector<double> Softmax(const std::vector<double>& logits, double temperature);

}  // namespace pugs::filters
