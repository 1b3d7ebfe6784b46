// CPU differentiable 3D Gaussian rasterizer (3DGS forward/backward plus the PGSR planar
// outputs), tiled, SIMD across pixels, TBB across tiles.
#pragma once

#include <memory>

#include "pugs/raster/types.h"

namespace pugs::raster {

/// \brief Options of a Rasterizer that stay fixed over its life.
struct RasterizerOptions {
  /// Worker threads of the rasterizer's own TBB arena; 0 = all hardware threads.
  int num_threads = 0;
  /// Kernel instruction set: "auto" (best the CPU supports), "avx512", "avx2" or "scalar".
  std::string isa = "auto";

  bool Check() const;
};

/// \brief Renders Gaussians and back-propagates image gradients to their parameters.
///
/// T = float uses the SIMD kernels; T = double runs the same algorithm in scalar double
/// precision (used for finite-difference checks). The object owns a reusable workspace, so
/// repeated Forward/Backward calls of similar size do not allocate. Backward uses the state of
/// the last Forward and must get the same camera and Gaussians. Results do not depend on the
/// number of threads. One object must not be used from several threads at once (it is
/// parallel inside); use one per thread.
template <typename T>
class BasicRasterizer {
 public:
  explicit BasicRasterizer(const RasterizerOptions& options = {});
  ~BasicRasterizer();
  BasicRasterizer(const BasicRasterizer&) = delete;
  BasicRasterizer& operator=(const BasicRasterizer&) = delete;

  /// \brief Renders the requested images. Gaussians with NaN/Inf parameters or a zero
  /// quaternion are skipped (counted in stats().num_invalid); a zero-size camera gives empty
  /// images; an invalid camera or inconsistent Gaussians give an error.
  RasterStatus Forward(const RasterCamera& camera, const BasicGaussians<T>& gaussians,
                       const RenderOptions& options, BasicRenderImages<T>* images);

  /// \brief Gradients of a scalar loss given dL/d(image) for any subset of the rendered
  /// images (empty vectors = zero gradient). Overwrites *gradients.
  RasterStatus Backward(const RasterCamera& camera, const BasicGaussians<T>& gaussians,
                        const BasicRenderImages<T>& image_gradients, BasicGaussianGradients<T>* gradients);

  /// \brief The blend weights of the pixels `pixels` (each y * width + x) as Forward would
  /// blend them: every channel of such a pixel is sum_i w_i c_i (+ T background), so with the
  /// geometry fixed a channel and its gradient follow from the weights alone, without rendering
  /// or back-propagating whole images (what training features on sampled pixels needs). Same
  /// rules as Forward (alpha = min(0.99, o exp(power)), alpha < 1/255 skipped, a pixel stops
  /// before its transmittance falls below 1e-4), evaluated per pixel in scalar code, so in
  /// float the weights agree with Forward's SIMD blending to about 1e-6. Pixels outside the
  /// image are an error. It replaces the last Forward's state: call Forward again before a Backward.
  RasterStatus PixelWeights(const RasterCamera& camera, const BasicGaussians<T>& gaussians,
                            const std::vector<int64_t>& pixels, BasicPixelWeights<T>* weights);

  const RenderStats& stats() const;
  /// \brief Kernel instruction set in use ("avx512", "avx2" or "scalar").
  const char* isa() const;
  int num_threads() const;
  /// \brief Bytes currently reserved by the workspace.
  size_t workspace_bytes() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

using Rasterizer = BasicRasterizer<float>;

}  // namespace pugs::raster
