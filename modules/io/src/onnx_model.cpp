#include "pugs/io/onnx_model.h"

#include <opencv2/dnn/all_layers.hpp>
#include <opencv2/dnn/layer.hpp>
#include <opencv2/dnn/shape_utils.hpp>

#include <opencv2/core.hpp>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <map>
#include <mutex>
#include <string>
#include <vector>

#include "layer_kernels.h"
#include "pugs/core/error.h"

namespace pugs::io {
namespace {

// A cv::Exception, which the importer and forward() report with the layer's name.
void Require(bool condition, const char* problem) {
  if (!condition) CV_Error(cv::Error::StsBadArg, problem);
}

// ONNX LayerNormalization (opset 17): Y = (X - mean) / sqrt(var + epsilon) * Scale + B over
// the axes [axis, rank), mean and (biased) variance accumulated in double as stash_type 1
// asks; optional outputs Mean and InvStdDev with those axes kept as 1. Scale and B come as
// the importer gives them: constant initialisers in blobs(), computed ones as inputs; each
// must hold one value per normalised element (or a single value).
class OnnxLayerNormalization : public cv::dnn::Layer {
 public:
  explicit OnnxLayerNormalization(const cv::dnn::LayerParams& params) : cv::dnn::Layer(params) {
    axis_ = params.get<int>("axis", -1);
    epsilon_ = params.get<float>("epsilon", 1e-5f);
  }

  static cv::Ptr<cv::dnn::Layer> Create(cv::dnn::LayerParams& params) {
    return cv::makePtr<OnnxLayerNormalization>(params);
  }

  bool getMemoryShapes(const std::vector<cv::dnn::MatShape>& inputs, const int required_outputs,
                       std::vector<cv::dnn::MatShape>& outputs,
                       std::vector<cv::dnn::MatShape>& /*internals*/) const override {
    Require(!inputs.empty(), "LayerNormalization: no computed input X");
    const cv::dnn::MatShape& x = inputs[0];
    const int axis = NormalisedAxis(static_cast<int>(x.size()));
    const std::size_t inner = cv::dnn::total(x, axis);
    const std::size_t scale = inputs.size() > 1 ? cv::dnn::total(inputs[1])
                              : blobs.empty()   ? 0
                                                : blobs[0].total();
    const std::size_t bias = inputs.size() > 2  ? cv::dnn::total(inputs[2])
                             : blobs.size() > 1 ? blobs[1].total()
                                                : inner;
    Require(scale == inner || scale == 1,
            "LayerNormalization: Scale must hold one value per normalised element");
    Require(bias == inner || bias == 1, "LayerNormalization: B must hold one value per normalised element");
    Require(required_outputs <= 3, "LayerNormalization has at most three outputs");
    outputs.assign(1, x);
    cv::dnn::MatShape reduced = x;
    for (std::size_t d = static_cast<std::size_t>(axis); d < reduced.size(); ++d) reduced[d] = 1;
    for (int k = 1; k < required_outputs; ++k) outputs.push_back(reduced);
    return false;
  }

  void forward(cv::InputArrayOfArrays inputs_arr, cv::OutputArrayOfArrays outputs_arr,
               cv::OutputArrayOfArrays /*internals_arr*/) override {
    std::vector<cv::Mat> inputs, outputs;
    inputs_arr.getMatVector(inputs);
    outputs_arr.getMatVector(outputs);
    const cv::Mat& x = inputs[0];
    Require(x.type() == CV_32F, "LayerNormalization: float input only");
    const cv::Mat& scale = inputs.size() > 1 ? inputs[1] : blobs[0];
    const cv::Mat* bias = inputs.size() > 2 ? &inputs[2] : blobs.size() > 1 ? &blobs[1] : nullptr;
    const int axis = NormalisedAxis(x.dims);
    const std::size_t inner = cv::dnn::total(cv::dnn::shape(x), axis);
    const std::size_t outer = inner == 0 ? 0 : x.total() / inner;
    const float* gamma = scale.ptr<float>();
    const float* beta = bias ? bias->ptr<float>() : nullptr;
    const bool one_gamma = scale.total() == 1, one_beta = bias && bias->total() == 1;
    const float* in = x.ptr<float>();
    float* out = outputs[0].ptr<float>();
    float* mean_out = outputs.size() > 1 ? outputs[1].ptr<float>() : nullptr;
    float* inv_std_out = outputs.size() > 2 ? outputs[2].ptr<float>() : nullptr;
    // Rows in parallel; each sum in four independent parts, which the compiler can vectorise
    // (one chain of dependent double adds cost 2 ns per value: 0.13 s of a ViT-B/16's forward).
    const auto sum_of = [inner](const float* row, double centre, bool squared) {
      double part[4] = {0.0, 0.0, 0.0, 0.0};
      std::size_t i = 0;
      for (; i + 4 <= inner; i += 4)
        for (int k = 0; k < 4; ++k) {
          const double d = row[i + k] - centre;
          part[k] += squared ? d * d : d;
        }
      double total = (part[0] + part[1]) + (part[2] + part[3]);
      for (; i < inner; ++i) total += squared ? (row[i] - centre) * (row[i] - centre) : row[i] - centre;
      return total;
    };
    constexpr std::size_t kRowsPerTask = 16;
    cv::parallel_for_(
        cv::Range(0, static_cast<int>((outer + kRowsPerTask - 1) / kRowsPerTask)), [&](const cv::Range& r) {
          for (std::size_t o = static_cast<std::size_t>(r.start) * kRowsPerTask;
               o < std::min(outer, static_cast<std::size_t>(r.end) * kRowsPerTask); ++o) {
            const float* row = in + o * inner;
            float* y = out + o * inner;
            const double mean = sum_of(row, 0.0, false) / static_cast<double>(inner);
            const double squares = sum_of(row, mean, true);
            const double inv_std = 1.0 / std::sqrt(squares / static_cast<double>(inner) + epsilon_);
            for (std::size_t i = 0; i < inner; ++i) {
              const double g = gamma[one_gamma ? 0 : i];
              const double b = beta ? beta[one_beta ? 0 : i] : 0.0;
              y[i] = static_cast<float>((row[i] - mean) * inv_std * g + b);
            }
            if (mean_out) mean_out[o] = static_cast<float>(mean);
            if (inv_std_out) inv_std_out[o] = static_cast<float>(inv_std);
          }
        });
  }

 private:
  int NormalisedAxis(int rank) const {
    const int axis = axis_ < 0 ? axis_ + rank : axis_;
    Require(axis >= 0 && axis < rank, "LayerNormalization: axis outside the input's rank");
    return axis;
  }

  int axis_ = -1;
  float epsilon_ = 1e-5f;
};

// ONNX Einsum with one or two operands, explicit ("ij,jk->ik") or implicit output, letters
// only (no "..." broadcasting, no label repeated within one operand; every label one size).
// Two operands are contracted as a batched matrix product: the labels both keep are the
// batch, those only one keeps its rows or columns, those neither keeps the sum (cv::gemm per
// batch); labels of one operand only that the output drops are summed first. The importer
// gives computed operands as inputs and constant ones in blobs(), which loses their order:
// the layer takes the computed operands first (scripts/prepare_onnx_model.py moves constants
// last in the equation). Needed by SAM's image encoder (its decomposed relative positions).
class OnnxEinsum : public cv::dnn::Layer {
 public:
  explicit OnnxEinsum(const cv::dnn::LayerParams& params) : cv::dnn::Layer(params) {
    std::string equation;
    for (char c : params.get<cv::String>("equation", "")) {
      if (!std::isspace(static_cast<unsigned char>(c))) equation += c;
    }
    Require(equation.find('.') == std::string::npos, "Einsum: '...' (broadcast) equations are not supported");
    const std::size_t arrow = equation.find("->");
    const std::string lhs = equation.substr(0, arrow);
    std::size_t start = 0;
    while (true) {
      const std::size_t comma = lhs.find(',', start);
      terms_.push_back(lhs.substr(start, comma == std::string::npos ? std::string::npos : comma - start));
      if (comma == std::string::npos) break;
      start = comma + 1;
    }
    Require(terms_.size() == 1 || terms_.size() == 2, "Einsum: one or two operands only");
    std::map<char, int> count;
    for (const std::string& t : terms_) {
      for (char c : t) {
        Require(std::isalpha(static_cast<unsigned char>(c)) != 0, "Einsum: labels must be letters");
        Require(std::count(t.begin(), t.end(), c) == 1, "Einsum: a label repeated within one operand");
        ++count[c];
      }
    }
    if (arrow != std::string::npos) {
      output_ = equation.substr(arrow + 2);
      for (char c : output_) {
        Require(count.count(c) == 1, "Einsum: an output label that no operand has");
        Require(std::count(output_.begin(), output_.end(), c) == 1, "Einsum: a label repeated in the output");
      }
    } else {
      for (const auto& [c, n] : count)  // implicit: the labels seen once, in alphabetical order
        if (n == 1) output_ += c;
    }
  }

  static cv::Ptr<cv::dnn::Layer> Create(cv::dnn::LayerParams& params) {
    return cv::makePtr<OnnxEinsum>(params);
  }

  bool getMemoryShapes(const std::vector<cv::dnn::MatShape>& inputs, const int /*required_outputs*/,
                       std::vector<cv::dnn::MatShape>& outputs,
                       std::vector<cv::dnn::MatShape>& /*internals*/) const override {
    std::vector<cv::dnn::MatShape> shapes = inputs;
    for (const cv::Mat& b : blobs) shapes.push_back(cv::dnn::shape(b));
    const std::map<char, int> sizes = Sizes(shapes);
    cv::dnn::MatShape out;
    for (char c : output_) out.push_back(sizes.at(c));
    if (out.empty()) out.push_back(1);  // a scalar, as OpenCV holds one
    outputs.assign(1, out);
    return false;
  }

  void forward(cv::InputArrayOfArrays inputs_arr, cv::OutputArrayOfArrays outputs_arr,
               cv::OutputArrayOfArrays /*internals_arr*/) override {
    std::vector<cv::Mat> operands, outputs;
    inputs_arr.getMatVector(operands);
    outputs_arr.getMatVector(outputs);
    for (const cv::Mat& b : blobs) operands.push_back(b);
    std::vector<cv::dnn::MatShape> shapes;
    for (const cv::Mat& m : operands) {
      Require(m.type() == CV_32F, "Einsum: float operands only");
      shapes.push_back(cv::dnn::shape(m));
    }
    const std::map<char, int> sizes = Sizes(shapes);
    float* out = outputs[0].ptr<float>();
    if (terms_.size() == 1) {
      Rearrange(operands[0], terms_[0], output_, sizes, out);
      return;
    }
    // Label roles: the batch (both operands and the output), rows (first and output), columns
    // (second and output), the contraction (both, not the output).
    const std::string &a = terms_[0], &b = terms_[1];
    std::string batch, rows, cols, sum;
    for (char c : output_) {
      const bool in_a = a.find(c) != std::string::npos, in_b = b.find(c) != std::string::npos;
      (in_a && in_b ? batch : in_a ? rows : cols) += c;
    }
    for (char c : a)
      if (b.find(c) != std::string::npos && output_.find(c) == std::string::npos) sum += c;
    const auto extent = [&](const std::string& labels) {
      int n = 1;
      for (char c : labels) n *= sizes.at(c);
      return n;
    };
    const int nb = extent(batch), nr = extent(rows), nc = extent(cols), ns = extent(sum);
    const auto all_kept = [&](const std::string& term) {
      return std::all_of(term.begin(), term.end(),
                         [&](char c) { return output_.find(c) != std::string::npos; });
    };
    if (sum.empty() && all_kept(a) && all_kept(b)) {
      ElementwiseProduct(operands[0], operands[1], sizes, out);  // a broadcast, in the output's order
      return;
    }
    // Each operand as [batch, rows or columns, sum] / [batch, sum, columns]; labels of one
    // operand only that the output drops are summed away by Rearrange.
    std::vector<float> left(static_cast<std::size_t>(nb) * nr * ns),
        right(static_cast<std::size_t>(nb) * ns * nc);
    Rearrange(operands[0], a, batch + rows + sum, sizes, left.data());
    Rearrange(operands[1], b, batch + sum + cols, sizes, right.data());
    const std::string labels = batch + rows + cols;
    // The product goes straight to the output when it is in the output's order (SAM's
    // broadcasts, an outer product with ones), else through a buffer.
    std::vector<float> buffer;
    float* product = out;
    if (labels != output_) {
      buffer.resize(static_cast<std::size_t>(nb) * nr * nc);
      product = buffer.data();
    }
    for (int k = 0; k < nb; ++k) {
      const float* lk = left.data() + static_cast<std::size_t>(k) * nr * ns;
      const float* rk = right.data() + static_cast<std::size_t>(k) * ns * nc;
      float* pk = product + static_cast<std::size_t>(k) * nr * nc;
      if (sum.empty()) {  // nothing contracted: an outer product, no gemm needed
        for (int i = 0; i < nr; ++i)
          for (int j = 0; j < nc; ++j) pk[static_cast<std::size_t>(i) * nc + j] = lk[i] * rk[j];
      } else if (ns == 0) {
        std::fill(pk, pk + static_cast<std::size_t>(nr) * nc, 0.0f);
      } else {
        const cv::Mat l(nr, ns, CV_32F, const_cast<float*>(lk)), r(ns, nc, CV_32F, const_cast<float*>(rk));
        cv::Mat p(nr, nc, CV_32F, pk);
        cv::gemm(l, r, 1.0, cv::noArray(), 0.0, p);
      }
    }
    if (labels == output_) return;
    cv::dnn::MatShape product_shape;
    for (char c : labels) product_shape.push_back(sizes.at(c));
    if (product_shape.empty()) product_shape.push_back(1);
    const cv::Mat whole(static_cast<int>(product_shape.size()), product_shape.data(), CV_32F, product);
    Rearrange(whole, labels.empty() ? std::string() : labels, output_, sizes, out);
  }

 private:
  // Each label's size, checked across the operands; refuses operands that do not fit the terms.
  std::map<char, int> Sizes(std::vector<cv::dnn::MatShape> shapes) const {
    Require(shapes.size() == terms_.size(),
            "Einsum: the operand count differs from the equation's (computed operands come first, then "
            "constants; see scripts/prepare_onnx_model.py)");
    std::map<char, int> sizes;
    for (std::size_t k = 0; k < terms_.size(); ++k) {
      cv::dnn::MatShape& s = shapes[k];
      // OpenCV holds a 1-D constant as a 2-D Mat (n x 1) and a scalar as 1 x 1: drop such 1s.
      while (s.size() > terms_[k].size() && std::find(s.begin(), s.end(), 1) != s.end())
        s.erase(std::find(s.rbegin(), s.rend(), 1).base() - 1);
      Require(
          s.size() == terms_[k].size(),
          "Einsum: an operand's rank differs from its term (computed operands come first, then constants; "
          "see scripts/prepare_onnx_model.py)");
      for (std::size_t d = 0; d < terms_[k].size(); ++d) {
        const auto [it, added] = sizes.emplace(terms_[k][d], s[d]);
        Require(added || it->second == s[d],
                "Einsum: one label with two sizes (broadcasting is not supported)");
      }
    }
    return sizes;
  }

  // out (the output's labels) = a * b where every label of a and b is kept: each output element
  // reads one element of each (SAM's broadcasts, an outer product with ones). Runs of the
  // output's last label, strided in a and b.
  void ElementwiseProduct(const cv::Mat& a_mat, const cv::Mat& b_mat, const std::map<char, int>& sizes,
                          float* out) const {
    const auto strides = [&](const std::string& term) {
      std::vector<std::size_t> s(output_.size(), 0);
      for (std::size_t d = 0; d < term.size(); ++d) {
        std::size_t step = 1;
        for (std::size_t e = d + 1; e < term.size(); ++e) step *= static_cast<std::size_t>(sizes.at(term[e]));
        s[output_.find(term[d])] = step;
      }
      return s;
    };
    const cv::Mat a_dense = a_mat.isContinuous() ? a_mat : a_mat.clone();
    const cv::Mat b_dense = b_mat.isContinuous() ? b_mat : b_mat.clone();
    const float *pa = a_dense.ptr<float>(), *pb = b_dense.ptr<float>();
    const std::vector<std::size_t> sa = strides(terms_[0]), sb = strides(terms_[1]);
    const std::size_t dims = output_.size();
    if (dims == 0) {
      out[0] = pa[0] * pb[0];
      return;
    }
    std::vector<std::size_t> extent(dims), index(dims - 1, 0);
    std::size_t total = 1;
    for (std::size_t d = 0; d < dims; ++d)
      total *= extent[d] = static_cast<std::size_t>(sizes.at(output_[d]));
    const std::size_t run = extent[dims - 1], la = sa[dims - 1], lb = sb[dims - 1];
    std::size_t oa = 0, ob = 0;
    for (std::size_t o = 0; o < total; o += run) {
      for (std::size_t i = 0; i < run; ++i) out[o + i] = pa[oa + i * la] * pb[ob + i * lb];
      for (std::size_t e = dims - 1; e-- > 0;) {  // odometer over the other output labels
        ++index[e];
        oa += sa[e];
        ob += sb[e];
        if (index[e] < extent[e]) break;
        oa -= sa[e] * extent[e];
        ob -= sb[e] * extent[e];
        index[e] = 0;
      }
    }
  }

  // dst (labels `to`, dense, row-major) = src (labels `from`) summed over the labels `to` lacks.
  static void Rearrange(const cv::Mat& src, const std::string& from, const std::string& to,
                        const std::map<char, int>& sizes, float* dst) {
    std::size_t total = 1;
    for (char c : to) total *= static_cast<std::size_t>(sizes.at(c));
    std::fill(dst, dst + total, 0.0f);
    // Strides of `to` for each label of `from` (0 where summed).
    std::vector<std::size_t> stride(from.size(), 0), extent(from.size(), 1);
    for (std::size_t d = 0; d < from.size(); ++d) {
      extent[d] = static_cast<std::size_t>(sizes.at(from[d]));
      const std::size_t at = to.find(from[d]);
      if (at == std::string::npos) continue;
      std::size_t s = 1;
      for (std::size_t e = at + 1; e < to.size(); ++e) s *= static_cast<std::size_t>(sizes.at(to[e]));
      stride[d] = s;
    }
    const cv::Mat dense = src.isContinuous() ? src : src.clone();
    const float* in = dense.ptr<float>();
    if (from == to) {
      std::copy(in, in + total, dst);
      return;
    }
    // Runs of the last label: contiguous in dst too when it stays last (a row copy or add).
    std::size_t run = 1, dims = from.size();
    if (dims > 0 && stride[dims - 1] == 1) {
      run = extent[dims - 1];
      --dims;
    }
    std::vector<std::size_t> index(dims, 0);
    std::size_t offset = 0;
    for (std::size_t k = 0; k < dense.total(); k += run) {
      float* d = dst + offset;
      const float* s = in + k;
      for (std::size_t i = 0; i < run; ++i) d[i] += s[i];
      for (std::size_t e = dims; e-- > 0;) {  // odometer over the other labels, last fastest
        ++index[e];
        offset += stride[e];
        if (index[e] < extent[e]) break;
        offset -= stride[e] * extent[e];
        index[e] = 0;
      }
    }
  }

  std::vector<std::string> terms_;
  std::string output_;
};

// The instruction set of pugs' layers over OpenCV 4.6's (SetOnnxKernelIsa).
enum class KernelIsa : int { kOpenCv = 0, kAvx2 = 1, kAvx512 = 2 };
std::atomic<int> g_kernel_isa{-1};  // -1: not chosen yet (PUGS_ONNX_ISA or auto on first use)

bool CpuHasAvx2Fma() { return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma"); }
bool CpuHasAvx512() { return CpuHasAvx2Fma() && __builtin_cpu_supports("avx512f"); }

KernelIsa CurrentKernelIsa() {
  if (g_kernel_isa.load() < 0)
    SetOnnxKernelIsa(std::getenv("PUGS_ONNX_ISA") ? std::getenv("PUGS_ONNX_ISA") : "auto");
  return static_cast<KernelIsa>(g_kernel_isa.load());
}

// The operands of products by constant weights (SetOnnxMatmulPrecision).
std::atomic<int> g_matmul_bf16{-1};  // -1: not chosen yet (PUGS_ONNX_PRECISION or fp32 on first use)

bool CpuHasAvx512Bf16() { return CpuHasAvx512() && __builtin_cpu_supports("avx512bf16"); }

// x in bfloat16 (its upper 16 bits), rounded to nearest even as vcvtneps2bf16 rounds the rows
// (layer_kernels_avx512bf16.cpp): a subnormal becomes zero of its sign, a NaN stays a NaN.
unsigned short RoundToBf16(float x) {
  std::uint32_t bits;
  std::memcpy(&bits, &x, sizeof bits);
  if ((bits & 0x7f800000u) == 0) return static_cast<unsigned short>((bits >> 16) & 0x8000u);
  if ((bits & 0x7fffffffu) > 0x7f800000u) return static_cast<unsigned short>((bits >> 16) | 0x0040u);
  bits += 0x7fffu + ((bits >> 16) & 1u);
  return static_cast<unsigned short>(bits >> 16);
}

bool MatmulInBf16() {
  if (g_matmul_bf16.load() < 0)
    SetOnnxMatmulPrecision(std::getenv("PUGS_ONNX_PRECISION") ? std::getenv("PUGS_ONNX_PRECISION") : "fp32");
  return g_matmul_bf16.load() == 1;
}

// The base of pugs' layers over OpenCV's own (below): shapes, finalisation and FLOPs are those
// of the OpenCV layer it wraps, which also runs whatever a subclass's forward() leaves to it.
template <typename OpenCvLayer>
class OverOpenCvLayer : public cv::dnn::Layer {
 public:
  explicit OverOpenCvLayer(const cv::dnn::LayerParams& params)
      : cv::dnn::Layer(params), opencv_(OpenCvLayer::create(params)) {}

  bool getMemoryShapes(const std::vector<cv::dnn::MatShape>& inputs, const int required_outputs,
                       std::vector<cv::dnn::MatShape>& outputs,
                       std::vector<cv::dnn::MatShape>& internals) const override {
    return opencv_->getMemoryShapes(inputs, required_outputs, outputs, internals);
  }

  void finalize(cv::InputArrayOfArrays inputs, cv::OutputArrayOfArrays outputs) override {
    opencv_->finalize(inputs, outputs);
  }

  int64 getFLOPS(const std::vector<cv::dnn::MatShape>& inputs,
                 const std::vector<cv::dnn::MatShape>& outputs) const override {
    return opencv_->getFLOPS(inputs, outputs);
  }

 protected:
  // The forward's tensors, when `fast` (the subclass has a kernel) and they come as Mats (not
  // UMats); else none, which leaves them to opencv_.
  static void Tensors(bool fast, cv::InputArrayOfArrays inputs_arr, cv::OutputArrayOfArrays outputs_arr,
                      std::vector<cv::Mat>& inputs, std::vector<cv::Mat>& outputs) {
    if (!fast || inputs_arr.kind() != cv::_InputArray::STD_VECTOR_MAT) return;
    inputs_arr.getMatVector(inputs);
    outputs_arr.getMatVector(outputs);
  }
  static bool DenseFloat(const cv::Mat& m) { return m.type() == CV_32F && m.isContinuous(); }
  // One dense float tensor in and one of as many values out (element-wise layers, softmax).
  static bool OneDenseFloatEach(const std::vector<cv::Mat>& inputs, const std::vector<cv::Mat>& outputs) {
    return inputs.size() == 1 && outputs.size() == 1 && DenseFloat(inputs[0]) && DenseFloat(outputs[0]) &&
           outputs[0].total() == inputs[0].total();
  }
  // run(first, last) over [0, n) in parallel, in tasks of 16,384 values.
  template <typename Run>
  static void InChunksOfValues(std::size_t n, const Run& run) {
    constexpr std::size_t kValuesPerTask = 1 << 14;
    cv::parallel_for_(cv::Range(0, static_cast<int>((n + kValuesPerTask - 1) / kValuesPerTask)),
                      [&](const cv::Range& r) {
                        run(static_cast<std::size_t>(r.start) * kValuesPerTask,
                            std::min(n, static_cast<std::size_t>(r.end) * kValuesPerTask));
                      });
  }

  cv::Ptr<OpenCvLayer> opencv_;
};

// pugs' matrix multiply for OpenCV's InnerProduct layer, which the importer makes of MatMul
// and Gemm. With constant weights [N, K] (every projection and MLP of a transformer), the
// weights are packed once into panels of 16 or 32 columns and each block of rows is multiplied
// by a register-blocked AVX2 or AVX-512 kernel (layer_kernels.h); a product of two computed
// tensors (attention's q k^T, weights times v) is multiplied slice by slice the same way. Each
// output element is the bias plus the products in K order, one fused multiply-add each.
// OpenCV 4.6 computes every row as a matrix-vector product, re-reading the weights per row.
// Everything else (several inputs, other types or shapes, instruction set "opencv") goes to
// OpenCV's own layer, which this one wraps, so shapes and those results stay OpenCV's.
class PugsInnerProduct : public OverOpenCvLayer<cv::dnn::InnerProductLayer> {
 public:
  explicit PugsInnerProduct(const cv::dnn::LayerParams& params) : OverOpenCvLayer(params) {
    const KernelIsa kernel = CurrentKernelIsa();
    // The kernels take the forms torch exports give the importer: MatMul (no Gemm attributes),
    // or Gemm with alpha = beta = 1, A as it is and constant B given as [N, K] (transB = 1).
    // Any other Gemm stays with OpenCV's layer.
    const bool gemm =
        params.has("alpha") || params.has("beta") || params.has("transA") || params.has("transB");
    if (kernel == KernelIsa::kOpenCv ||
        (gemm && (params.get<float>("alpha", 1.0f) != 1.0f || params.get<float>("beta", 1.0f) != 1.0f ||
                  params.get<bool>("transA", false) || !params.get<bool>("transB", false) || blobs.empty())))
      return;
    width_ = kernel == KernelIsa::kAvx512 ? internal::kGemmPanelWidthAvx512 : internal::kGemmPanelWidthAvx2;
    panel_ = kernel == KernelIsa::kAvx512 ? &internal::GemmPanelAvx512 : &internal::GemmPanelAvx2;
    const bool bf16 = kernel == KernelIsa::kAvx512 && MatmulInBf16();
    const int outputs = params.get<int>("num_output", 0);
    if (blobs.empty() || outputs <= 0 || blobs[0].type() != CV_32F || !blobs[0].isContinuous() ||
        blobs[0].total() % static_cast<std::size_t>(outputs) != 0)
      return;
    const bool bias = params.get<bool>("bias_term", true);
    if (bias && (blobs.size() < 2 || blobs[1].type() != CV_32F ||
                 blobs[1].total() != static_cast<std::size_t>(outputs)))
      return;
    n_ = outputs;
    k_ = static_cast<int>(blobs[0].total() / static_cast<std::size_t>(outputs));
    axis_ = params.get<int>("axis", 1);
    // Packed once: panel p holds columns [p W, p W + W) as k rows of W, the last one
    // zero-padded. (A copy of the weights: packing per forward cost 45 % at batch 1.) In
    // bfloat16, rows 2q and 2q + 1 side by side per column, k padded to even.
    const int count = (n_ + width_ - 1) / width_;
    const float* w = blobs[0].ptr<float>();
    if (bf16) {
      pairs_ = (k_ + 1) / 2;
      panels_bf16_.assign(static_cast<std::size_t>(count) * pairs_ * 2 * width_, 0);
      for (int j = 0; j < n_; ++j) {
        unsigned short* column = panels_bf16_.data() +
                                 static_cast<std::size_t>(j / width_) * pairs_ * 2 * width_ +
                                 2 * (j % width_);
        for (int q = 0; q < k_; ++q)
          column[static_cast<std::size_t>(q / 2) * 2 * width_ + q % 2] =
              RoundToBf16(w[static_cast<std::size_t>(j) * k_ + q]);
      }
    } else {
      panels_.assign(static_cast<std::size_t>(count) * k_ * width_, 0.0f);
      for (int j = 0; j < n_; ++j) {
        float* column = panels_.data() + static_cast<std::size_t>(j / width_) * k_ * width_ + j % width_;
        for (int q = 0; q < k_; ++q)
          column[static_cast<std::size_t>(q) * width_] = w[static_cast<std::size_t>(j) * k_ + q];
      }
    }
    // Padded to whole panels (the kernels read a panel's width of bias).
    bias_.assign(static_cast<std::size_t>(count) * width_, 0.0f);
    if (bias) std::copy(blobs[1].ptr<float>(), blobs[1].ptr<float>() + n_, bias_.begin());
  }

  static cv::Ptr<cv::dnn::Layer> Create(cv::dnn::LayerParams& params) {
    return cv::makePtr<PugsInnerProduct>(params);
  }

  void forward(cv::InputArrayOfArrays inputs_arr, cv::OutputArrayOfArrays outputs_arr,
               cv::OutputArrayOfArrays internals_arr) override {
    std::vector<cv::Mat> inputs, outputs;
    Tensors(panel_ != nullptr, inputs_arr, outputs_arr, inputs, outputs);
    if (outputs.size() == 1 && DenseFloat(outputs[0]) && !inputs.empty() && DenseFloat(inputs[0])) {
      if (inputs.size() == 2 && blobs.empty() && DenseFloat(inputs[1]) &&
          MultiplyComputed(inputs[0], inputs[1], outputs[0]))
        return;
      if (inputs.size() == 1 && n_ > 0) {
        const cv::Mat& x = inputs[0];
        const int axis = cv::dnn::normalize_axis(axis_, x.dims);
        const std::size_t rows = x.total(0, axis);
        if (x.total(axis) == static_cast<std::size_t>(k_) && outputs[0].total() == rows * n_) {
          MultiplyPacked(x.ptr<float>(), rows, outputs[0].ptr<float>());
          return;
        }
      }
    }
    opencv_->forward(inputs_arr, outputs_arr, internals_arr);
  }

 private:
  static constexpr std::size_t kRowBlock = 96;  // a multiple of both kernels' 6 and 12 rows

  // C[rows, n_] = A[rows, k_] W^T + bias by the packed panels. Tasks of (block of rows,
  // panel), panels fastest, so that one thread's consecutive tasks reuse its block of rows
  // from cache.
  void MultiplyPacked(const float* a, std::size_t rows, float* c) const {
    const int count = (n_ + width_ - 1) / width_;
    const std::size_t blocks = (rows + kRowBlock - 1) / kRowBlock;
    // bfloat16: the rows rounded first (rows x k of work against the product's rows x k x n),
    // each padded with a zero to whole pairs.
    const std::size_t stride = static_cast<std::size_t>(pairs_) * 2;
    std::vector<unsigned short> rounded(pairs_ > 0 ? rows * stride : 0, 0);
    if (pairs_ > 0)
      cv::parallel_for_(cv::Range(0, static_cast<int>(blocks)), [&](const cv::Range& range) {
        for (std::size_t r = static_cast<std::size_t>(range.start) * kRowBlock;
             r < std::min(rows, static_cast<std::size_t>(range.end) * kRowBlock); ++r)
          internal::RoundToBf16Avx512Bf16(a + r * k_, k_, rounded.data() + r * stride);
      });
    cv::parallel_for_(cv::Range(0, static_cast<int>(blocks * count)), [&](const cv::Range& range) {
      for (int t = range.start; t < range.end; ++t) {
        const std::size_t r0 = static_cast<std::size_t>(t / count) * kRowBlock;
        const int p = t % count, block_rows = static_cast<int>(std::min(kRowBlock, rows - r0));
        const float* bias = bias_.data() + static_cast<std::size_t>(p) * width_;
        float* out = c + r0 * n_ + static_cast<std::size_t>(p) * width_;
        const int cols = std::min(width_, n_ - p * width_);
        if (pairs_ > 0)
          internal::GemmPanelAvx512Bf16(
              rounded.data() + r0 * stride, static_cast<long>(stride), block_rows, pairs_,
              panels_bf16_.data() + static_cast<std::size_t>(p) * stride * width_, bias, out, n_, cols);
        else
          panel_(a + r0 * k_, k_, block_rows, k_, panels_.data() + static_cast<std::size_t>(p) * k_ * width_,
                 bias, out, n_, cols);
      }
    });
  }

  // A product of two computed tensors, as OpenCV 4.6's layer computes it: [S..., m, n] x
  // [S..., n, k] -> [S..., m, k], slice by slice (no broadcasting). Tasks of (slice, panel of
  // W columns of B, block of rows), blocks fastest: a thread packs a panel (n x W) into its
  // own buffer once for its run of blocks. False (nothing written) for shapes outside that
  // form, which then go to OpenCV's layer.
  bool MultiplyComputed(const cv::Mat& a, const cv::Mat& b, cv::Mat& c) const {
    const int dims = a.dims;
    if (dims < 2 || b.dims != dims || c.dims != dims) return false;
    const int m = a.size[dims - 2], n = a.size[dims - 1], k = b.size[dims - 1];
    if (b.size[dims - 2] != n || c.size[dims - 2] != m || c.size[dims - 1] != k) return false;
    const std::size_t slices = a.total(0, dims - 2);
    if (b.total(0, dims - 2) != slices || c.total(0, dims - 2) != slices) return false;
    const std::size_t count = static_cast<std::size_t>((k + width_ - 1) / width_);
    const std::size_t blocks = (static_cast<std::size_t>(m) + kRowBlock - 1) / kRowBlock;
    const std::vector<float> zeros(count * width_, 0.0f);
    const float* pa = a.ptr<float>();
    const float* pb = b.ptr<float>();
    float* pc = c.ptr<float>();
    cv::parallel_for_(cv::Range(0, static_cast<int>(slices * count * blocks)), [&](const cv::Range& range) {
      std::vector<float> panel(static_cast<std::size_t>(n) * width_, 0.0f);
      std::size_t packed = static_cast<std::size_t>(-1);
      for (int t = range.start; t < range.end; ++t) {
        const std::size_t sp = static_cast<std::size_t>(t) / blocks;  // slice * count + panel
        const std::size_t slice = sp / count, r0 = static_cast<std::size_t>(t) % blocks * kRowBlock;
        const int first = static_cast<int>(sp % count) * width_, cols = std::min(width_, k - first);
        if (sp != packed) {
          for (int q = 0; q < n; ++q) {
            const float* row = pb + (slice * n + q) * k + first;
            float* dst = panel.data() + static_cast<std::size_t>(q) * width_;
            std::copy(row, row + cols, dst);
            std::fill(dst + cols, dst + width_, 0.0f);
          }
          packed = sp;
        }
        panel_(pa + (slice * m + r0) * n, n, static_cast<int>(std::min(kRowBlock, m - r0)), n, panel.data(),
               zeros.data(), pc + (slice * m + r0) * k + first, k, cols);
      }
    });
    return true;
  }

  using PanelKernel = void (*)(const float*, long, int, int, const float*, const float*, float*, long, int);
  PanelKernel panel_ = nullptr;  // null: OpenCV's layer does everything
  int n_ = 0, k_ = 0, axis_ = 1, width_ = 0;  // n_ = 0: no constant weights
  int pairs_ = 0;                             // > 0: the constant weights in bfloat16 (k / 2 rounded up)
  std::vector<float> panels_, bias_;
  std::vector<unsigned short> panels_bf16_;
};

// pugs' Softmax over OpenCV 4.6's, which computes a scalar exp per value (9 ns each here: 7 s
// of SAM ViT-B's 15 s forward, its global attention's 4096-wide rows): over the last axis of a
// float tensor, rows in parallel, each by a vector kernel (layer_kernels.h). Other axes, log
// softmax and kernel "opencv" go to OpenCV's layer, which this one wraps.
class PugsSoftmax : public OverOpenCvLayer<cv::dnn::SoftmaxLayer> {
 public:
  explicit PugsSoftmax(const cv::dnn::LayerParams& params) : OverOpenCvLayer(params) {
    const KernelIsa kernel = CurrentKernelIsa();
    axis_ = params.get<int>("axis", 1);
    if (kernel == KernelIsa::kOpenCv || params.get<bool>("log_softmax", false)) return;
    rows_ = kernel == KernelIsa::kAvx512 ? &internal::SoftmaxRowsAvx512 : &internal::SoftmaxRowsAvx2;
  }

  static cv::Ptr<cv::dnn::Layer> Create(cv::dnn::LayerParams& params) {
    return cv::makePtr<PugsSoftmax>(params);
  }

  void forward(cv::InputArrayOfArrays inputs_arr, cv::OutputArrayOfArrays outputs_arr,
               cv::OutputArrayOfArrays internals_arr) override {
    std::vector<cv::Mat> inputs, outputs;
    Tensors(rows_ != nullptr, inputs_arr, outputs_arr, inputs, outputs);
    if (!OneDenseFloatEach(inputs, outputs) || inputs[0].dims < 1) {
      opencv_->forward(inputs_arr, outputs_arr, internals_arr);
      return;
    }
    const cv::Mat& x = inputs[0];
    const int axis = cv::dnn::normalize_axis(axis_, x.dims);
    const std::size_t n = x.total(axis);
    if (n != static_cast<std::size_t>(x.size[axis]) || n == 0 || n > (1u << 30)) {  // not the last axis
      opencv_->forward(inputs_arr, outputs_arr, internals_arr);
      return;
    }
    const std::size_t rows = x.total() / n;
    const float* in = x.ptr<float>();
    float* out = outputs[0].ptr<float>();
    constexpr std::size_t kRowsPerTask = 64;
    cv::parallel_for_(
        cv::Range(0, static_cast<int>((rows + kRowsPerTask - 1) / kRowsPerTask)), [&](const cv::Range& r) {
          const std::size_t first = static_cast<std::size_t>(r.start) * kRowsPerTask;
          const std::size_t last = std::min(rows, static_cast<std::size_t>(r.end) * kRowsPerTask);
          rows_(in + first * n, out + first * n, static_cast<long>(last - first), static_cast<int>(n));
        });
  }

 private:
  using RowsKernel = void (*)(const float*, float*, long, int);
  RowsKernel rows_ = nullptr;  // null: OpenCV's layer does everything
  int axis_ = 1;
};

// pugs' Sigmoid over OpenCV 4.6's, which computes a scalar exp per value (CLIP's QuickGELU,
// x sigmoid(1.702 x), after every MLP's first product: 0.14 s of a ViT-B/16's 1.3 s forward at
// batch 16): chunks of values in parallel, each by a vector kernel (layer_kernels.h). Kernel
// "opencv" and anything but one dense float tensor go to OpenCV's layer, which this one wraps.
class PugsSigmoid : public OverOpenCvLayer<cv::dnn::SigmoidLayer> {
 public:
  explicit PugsSigmoid(const cv::dnn::LayerParams& params) : OverOpenCvLayer(params) {
    const KernelIsa kernel = CurrentKernelIsa();
    if (kernel == KernelIsa::kOpenCv) return;
    values_ = kernel == KernelIsa::kAvx512 ? &internal::SigmoidAvx512 : &internal::SigmoidAvx2;
  }

  static cv::Ptr<cv::dnn::Layer> Create(cv::dnn::LayerParams& params) {
    return cv::makePtr<PugsSigmoid>(params);
  }

  void forward(cv::InputArrayOfArrays inputs_arr, cv::OutputArrayOfArrays outputs_arr,
               cv::OutputArrayOfArrays internals_arr) override {
    std::vector<cv::Mat> inputs, outputs;
    Tensors(values_ != nullptr, inputs_arr, outputs_arr, inputs, outputs);
    if (!OneDenseFloatEach(inputs, outputs)) {
      opencv_->forward(inputs_arr, outputs_arr, internals_arr);
      return;
    }
    const float* in = inputs[0].ptr<float>();
    float* out = outputs[0].ptr<float>();  // may be `in`: OpenCV runs activations in place
    InChunksOfValues(inputs[0].total(), [&](std::size_t first, std::size_t last) {
      values_(in + first, out + first, static_cast<long>(last - first));
    });
  }

 private:
  using ValuesKernel = void (*)(const float*, float*, long);
  ValuesKernel values_ = nullptr;  // null: OpenCV's layer does everything
};

// pugs' Power over OpenCV 4.6's for its linear form (power 1: y = scale x + shift, what the
// importer makes of a Mul, Div or Add by a scalar constant, as CLIP's QuickGELU 1.702 x): chunks
// of values in parallel, y = scale x + shift rounded as OpenCV's layer rounds it (a product,
// then a sum), which took 0.08 s of a ViT-B/16's 1.1 s forward at batch 16 on its
// [16, 197, 3072] tensors. Other powers, kernel "opencv" and anything but one dense float
// tensor go to OpenCV's layer, which this one wraps.
class PugsPower : public OverOpenCvLayer<cv::dnn::PowerLayer> {
 public:
  explicit PugsPower(const cv::dnn::LayerParams& params) : OverOpenCvLayer(params) {
    scale_ = params.get<float>("scale", 1.0f);
    shift_ = params.get<float>("shift", 0.0f);
    linear_ = CurrentKernelIsa() != KernelIsa::kOpenCv && params.get<float>("power", 1.0f) == 1.0f;
  }

  static cv::Ptr<cv::dnn::Layer> Create(cv::dnn::LayerParams& params) {
    return cv::makePtr<PugsPower>(params);
  }

  void forward(cv::InputArrayOfArrays inputs_arr, cv::OutputArrayOfArrays outputs_arr,
               cv::OutputArrayOfArrays internals_arr) override {
    std::vector<cv::Mat> inputs, outputs;
    Tensors(linear_, inputs_arr, outputs_arr, inputs, outputs);
    if (!OneDenseFloatEach(inputs, outputs)) {
      opencv_->forward(inputs_arr, outputs_arr, internals_arr);
      return;
    }
    const float* in = inputs[0].ptr<float>();
    float* out = outputs[0].ptr<float>();  // may be `in`: OpenCV runs activations in place
    const float scale = scale_, shift = shift_;
    InChunksOfValues(inputs[0].total(), [&](std::size_t first, std::size_t last) {
      for (std::size_t i = first; i < last; ++i) {
        const float product = scale * in[i];  // rounded apart, as OpenCV's
        out[i] = product + shift;
      }
    });
  }

 private:
  float scale_ = 1.0f, shift_ = 0.0f;
  bool linear_ = false;  // false: OpenCV's layer does everything
};

// pugs' Permute over OpenCV 4.6's, which, past four axes (SAM's window partitions are 6-D),
// finds each element's source by divisions per element (2.7 s of SAM ViT-B's forward). Here
// the output is walked row by row (its last axis), the source offset kept by an odometer over
// the other axes: a row is one copy where the last axis stays last, else a strided gather. No
// arithmetic, so the result is OpenCV's exactly. Other types and orders that are not a
// permutation of every axis go to OpenCV's layer, which this one wraps.
class PugsPermute : public OverOpenCvLayer<cv::dnn::PermuteLayer> {
 public:
  explicit PugsPermute(const cv::dnn::LayerParams& params) : OverOpenCvLayer(params) {
    if (CurrentKernelIsa() == KernelIsa::kOpenCv || !params.has("order")) return;
    const cv::dnn::DictValue order = params.get("order");
    for (int i = 0; i < order.size(); ++i) order_.push_back(order.get<int>(i));
  }

  static cv::Ptr<cv::dnn::Layer> Create(cv::dnn::LayerParams& params) {
    return cv::makePtr<PugsPermute>(params);
  }

  void forward(cv::InputArrayOfArrays inputs_arr, cv::OutputArrayOfArrays outputs_arr,
               cv::OutputArrayOfArrays internals_arr) override {
    std::vector<cv::Mat> inputs, outputs;
    Tensors(!order_.empty(), inputs_arr, outputs_arr, inputs, outputs);
    if (inputs.size() != 1 || outputs.size() != 1 || !Permutes(inputs[0], outputs[0])) {
      opencv_->forward(inputs_arr, outputs_arr, internals_arr);
      return;
    }
    const cv::Mat& x = inputs[0];
    const int dims = x.dims;
    std::vector<std::size_t> extent(dims), stride(dims);  // per output axis: size, input stride
    std::size_t step = 1;
    std::vector<std::size_t> input_stride(dims);
    for (int a = dims - 1; a >= 0; --a) {
      input_stride[a] = step;
      step *= static_cast<std::size_t>(x.size[a]);
    }
    for (int i = 0; i < dims; ++i) {
      extent[i] = static_cast<std::size_t>(x.size[order_[i]]);
      stride[i] = input_stride[order_[i]];
    }
    const std::size_t run = extent[dims - 1], run_stride = stride[dims - 1];
    const std::size_t rows = run == 0 ? 0 : x.total() / run;
    const float* in = x.ptr<float>();
    float* out = outputs[0].ptr<float>();
    constexpr std::size_t kRowsPerTask = 64;
    cv::parallel_for_(
        cv::Range(0, static_cast<int>((rows + kRowsPerTask - 1) / kRowsPerTask)), [&](const cv::Range& r) {
          const std::size_t first = static_cast<std::size_t>(r.start) * kRowsPerTask;
          const std::size_t last = std::min(rows, static_cast<std::size_t>(r.end) * kRowsPerTask);
          std::vector<std::size_t> index(dims > 1 ? dims - 1 : 1, 0);
          std::size_t offset = 0, rest = first;
          for (int i = dims - 2; i >= 0; --i) {  // the first row's output index and input offset
            index[i] = rest % extent[i];
            rest /= extent[i];
            offset += index[i] * stride[i];
          }
          for (std::size_t row = first; row < last; ++row) {
            float* dst = out + row * run;
            if (run_stride == 1) {
              std::copy(in + offset, in + offset + run, dst);
            } else {
              for (std::size_t j = 0; j < run; ++j) dst[j] = in[offset + j * run_stride];
            }
            for (int i = dims - 2; i >= 0; --i) {  // odometer, last axis fastest
              offset += stride[i];
              if (++index[i] < extent[i]) break;
              offset -= stride[i] * extent[i];
              index[i] = 0;
            }
          }
        });
  }

 private:
  // True if `x` and `y` are dense float tensors and y's shape is x's in the order given.
  bool Permutes(const cv::Mat& x, const cv::Mat& y) const {
    if (!DenseFloat(x) || !DenseFloat(y) || x.dims != static_cast<int>(order_.size()) || y.dims != x.dims ||
        x.total() != y.total())
      return false;
    std::vector<bool> seen(order_.size(), false);
    for (std::size_t i = 0; i < order_.size(); ++i) {
      const int a = order_[i];
      if (a < 0 || a >= x.dims || seen[a] || y.size[static_cast<int>(i)] != x.size[a]) return false;
      seen[a] = true;
    }
    return true;
  }

  std::vector<int> order_;  // empty: OpenCV's layer does everything
};

struct Operator {
  const char* name;
  cv::dnn::LayerFactory::Constructor create;
};
constexpr Operator kOperators[] = {{"LayerNormalization", &OnnxLayerNormalization::Create},
                                   {"Einsum", &OnnxEinsum::Create}};

std::once_flag registered_once;
std::vector<std::string> registered;
std::mutex registered_mutex;

}  // namespace

void RegisterOnnxOperators() {
  std::call_once(registered_once, [] {
    std::vector<std::string> added;
    for (const Operator& op : kOperators) {
      // OpenCV creates the layers of the operators it knows by their ONNX names too
      // (a newer OpenCV has LayerNormalization); then its own stays in use.
      cv::dnn::LayerParams probe;
      probe.type = op.name;
      probe.name = "pugs_probe";
      bool native = false;
      try {
        QuietOpenCvLog quiet;
        native = !cv::dnn::LayerFactory::createLayerInstance(op.name, probe).empty();
      } catch (const cv::Exception&) {
        native = true;  // OpenCV knows the type (its constructor wanted real parameters)
      }
      if (native) continue;
      cv::dnn::LayerFactory::registerLayer(op.name, op.create);
      added.emplace_back(op.name);
    }
#if CV_VERSION_MAJOR == 4 && CV_VERSION_MINOR == 6
    // OpenCV keeps every constructor registered for a type and creates with the last one; the
    // InnerProduct, Softmax, Sigmoid, Power and Permute parameters the wrappers read are checked against
    // OpenCV 4.6's.
    cv::dnn::LayerFactory::registerLayer("InnerProduct", &PugsInnerProduct::Create);
    cv::dnn::LayerFactory::registerLayer("Softmax", &PugsSoftmax::Create);
    cv::dnn::LayerFactory::registerLayer("Sigmoid", &PugsSigmoid::Create);
    cv::dnn::LayerFactory::registerLayer("Power", &PugsPower::Create);
    cv::dnn::LayerFactory::registerLayer("Permute", &PugsPermute::Create);
#endif
    std::lock_guard<std::mutex> lock(registered_mutex);
    registered = std::move(added);
  });
}

std::vector<std::string> OnnxOperatorsAddedByPugs() {
  std::lock_guard<std::mutex> lock(registered_mutex);
  return registered;
}

void SetOnnxKernelIsa(const std::string& name) {
  KernelIsa kernel = KernelIsa::kOpenCv;
  if (name == "auto") {
    kernel = CpuHasAvx512() ? KernelIsa::kAvx512 : CpuHasAvx2Fma() ? KernelIsa::kAvx2 : KernelIsa::kOpenCv;
  } else if (name == "avx512" || name == "avx2") {
    if (!(name == "avx512" ? CpuHasAvx512() : CpuHasAvx2Fma()))
      throw OptionError("ONNX layer instruction set " + name + ": this CPU lacks it");
    kernel = name == "avx512" ? KernelIsa::kAvx512 : KernelIsa::kAvx2;
  } else if (name != "opencv") {
    throw OptionError("ONNX layer instruction set '" + name +
                      "' (PUGS_ONNX_ISA): not auto, avx512, avx2 or opencv");
  }
#if !(CV_VERSION_MAJOR == 4 && CV_VERSION_MINOR == 6)
  kernel = KernelIsa::kOpenCv;  // the wrapper is registered for OpenCV 4.6 only
#endif
  g_kernel_isa.store(static_cast<int>(kernel));
}

void SetOnnxMatmulPrecision(const std::string& name) {
  if (name != "fp32" && name != "bf16")
    throw OptionError("ONNX matrix product precision '" + name + "' (PUGS_ONNX_PRECISION): not fp32 or bf16");
  if (name == "bf16" && !CpuHasAvx512Bf16())
    throw OptionError("ONNX matrix product precision bf16: this CPU lacks AVX512-BF16");
  g_matmul_bf16.store(name == "bf16" ? 1 : 0);
}

std::string OnnxMatmulPrecision() {
  return MatmulInBf16() && CurrentKernelIsa() == KernelIsa::kAvx512 ? "bf16" : "fp32";
}

std::map<std::string, std::string> OnnxLayersInUse() {
  return {{"kernels", OnnxKernelIsa()}, {"matmul_precision", OnnxMatmulPrecision()}};
}

std::string OnnxKernelIsa() {
  switch (CurrentKernelIsa()) {
    case KernelIsa::kAvx512:
      return "avx512";
    case KernelIsa::kAvx2:
      return "avx2";
    case KernelIsa::kOpenCv:
      break;
  }
  return "opencv";
}

cv::dnn::Net ReadOnnxModel(const std::filesystem::path& path, const std::string& what) {
  if (path.empty()) throw OptionError("no " + what + " model given");
  // A bad PUGS_ONNX_ISA or PUGS_ONNX_PRECISION is an option error before anything is read.
  if (MatmulInBf16() && CurrentKernelIsa() != KernelIsa::kAvx512)
    throw OptionError("ONNX matrix product precision bf16 needs pugs' AVX-512 layers (PUGS_ONNX_ISA=" +
                      OnnxKernelIsa() + ")");
  if (!std::filesystem::is_regular_file(path)) throw DataError(path, "no such " + what + " model file");
  RegisterOnnxOperators();
  try {
    QuietOpenCvLog quiet;
    cv::dnn::Net net = cv::dnn::readNetFromONNX(path.string());
    if (net.empty())
      throw DataError(path, "OpenCV DNN imported an empty network from this " + what + " model");
    net.setPreferableBackend(cv::dnn::DNN_BACKEND_OPENCV);
    net.setPreferableTarget(cv::dnn::DNN_TARGET_CPU);
    return net;
  } catch (const cv::Exception& e) {
    // The importer's message names the node it cannot handle: keep that part, on one line
    // (OpenCV continues it on lines that start with "> ").
    const std::string what_opencv = e.what();
    const auto node = what_opencv.find("Node [");
    std::string message;
    bool line_start = false;
    for (std::size_t k = node == std::string::npos ? 0 : node; k < what_opencv.size() && message.size() < 400;
         ++k) {
      const char c = what_opencv[k];
      if (c == '\n') {
        line_start = true;
      } else if (!(line_start && (c == '>' || c == ' ' || c == '\t'))) {
        if (line_start && !message.empty()) message += ' ';
        line_start = false;
        message += c;
      }
    }
    throw DataError(path, std::string("OpenCV ") + CV_VERSION + " cannot import this " + what +
                              " model: " + message +
                              " (scripts/prepare_onnx_model.py rewrites torch.onnx and optimum exports "
                              "into forms it imports: docs/clip.md)");
  }
}

}  // namespace pugs::io
