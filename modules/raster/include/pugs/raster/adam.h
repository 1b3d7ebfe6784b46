// Adam optimiser over flat parameter arrays (PyTorch semantics, bias-corrected).
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace pugs::raster {

/// \brief Adam hyper-parameters (3DGS uses eps = 1e-15).
struct AdamOptions {
  double beta1 = 0.9;
  double beta2 = 0.999;
  double eps = 1e-15;

  bool Check() const { return beta1 >= 0 && beta1 < 1 && beta2 >= 0 && beta2 < 1 && eps >= 0; }
};

/// \brief First and second moments of one parameter array and its step count.
struct AdamMoments {
  std::vector<float> m, v;
  int64_t step = 0;
};

/// \brief One Adam step on params[0..n) with gradient grads and learning rate lr:
/// m = b1 m + (1 - b1) g, v = b2 v + (1 - b2) g^2,
/// p -= lr (m / (1 - b1^t)) / (sqrt(v / (1 - b2^t)) + eps). Moments are (re)sized to n.
void AdamStep(const AdamOptions& options, float lr, const float* grads, size_t n, float* params,
              AdamMoments* moments);

}  // namespace pugs::raster
