// Photometric training loss of 3DGS: (1 - w) L1 + w (1 - SSIM), with its exact gradient.
#pragma once

#include <vector>

namespace pugs::raster {

/// \brief Options of the 3DGS image loss (defaults as in 3DGS / PUGS: w = 0.2, 11x11 Gaussian
/// window with sigma 1.5, zero padding, C1 = 0.01^2, C2 = 0.03^2).
struct ImageLossOptions {
  double ssim_weight = 0.2;
  int window = 11;
  double sigma = 1.5;
  double c1 = 0.01 * 0.01;
  double c2 = 0.03 * 0.03;

  bool Check() const {
    return ssim_weight >= 0 && ssim_weight <= 1 && window >= 1 && window % 2 == 1 && sigma > 0;
  }
};

/// \brief L = (1 - w) mean|x - y| + w (1 - mean SSIM(x, y)) over planar images of `channels`
/// planes of height x width (means over all channels and pixels). Keeps its buffers between
/// calls.
template <typename T>
class BasicImageLoss {
 public:
  explicit BasicImageLoss(const ImageLossOptions& options = {});

  /// \brief Returns L; when grad is not null writes dL/dx there (same size as x).
  T Compute(const T* x, const T* y, int channels, int width, int height, T* grad);
  /// \brief SSIM of the last Compute (mean over channels and pixels).
  T last_ssim() const { return last_ssim_; }

 private:
  void Blur(const T* in, T* out, int width, int height);

  ImageLossOptions options_;
  std::vector<T> kernel_;
  std::vector<T> mu_x_, mu_y_, e_xx_, e_yy_, e_xy_, tmp_, prod_, a_mu_, a_xx_, a_xy_;
  std::vector<double> partial_;
  T last_ssim_ = 0;
};

using ImageLoss = BasicImageLoss<float>;

}  // namespace pugs::raster
