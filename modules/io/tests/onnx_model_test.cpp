// ONNX import through OpenCV DNN with pugs' layers for the operators OpenCV lacks
// (pugs/io/onnx_model.h), checked against a double-precision evaluation of the operator's
// definition. The models come from tests/data/make_onnx_models.py; their weights are formulas.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "pugs/core/error.h"
#include "pugs/io/onnx_model.h"

namespace {

const std::filesystem::path kData = std::filesystem::path(PUGS_SOURCE_DIR) / "modules/io/tests/data";

cv::Mat Input(int batch, int rows, int cols) {
  const int shape[] = {batch, rows, cols};
  cv::Mat x(3, shape, CV_32F);
  float* p = x.ptr<float>();
  for (int k = 0; k < batch * rows * cols; ++k)
    p[k] = static_cast<float>(std::sin(0.7 * k + 0.3) * (1 + k % 5));
  return x;
}

// ONNX LayerNormalization over the last `inner` values of each of `outer` rows, in double.
struct Normalised {
  std::vector<double> y, mean, inv_std;
};
Normalised LayerNormReference(const cv::Mat& x, std::size_t inner, double epsilon,
                              const std::vector<double>& scale, const std::vector<double>& bias) {
  Normalised r;
  const float* p = x.ptr<float>();
  for (std::size_t o = 0; o < x.total() / inner; ++o) {
    double mean = 0, var = 0;
    for (std::size_t i = 0; i < inner; ++i) mean += p[o * inner + i];
    mean /= static_cast<double>(inner);
    for (std::size_t i = 0; i < inner; ++i) var += (p[o * inner + i] - mean) * (p[o * inner + i] - mean);
    var /= static_cast<double>(inner);
    const double inv_std = 1.0 / std::sqrt(var + epsilon);
    for (std::size_t i = 0; i < inner; ++i)
      r.y.push_back((p[o * inner + i] - mean) * inv_std * scale[i] + (bias.empty() ? 0.0 : bias[i]));
    r.mean.push_back(mean);
    r.inv_std.push_back(inv_std);
  }
  return r;
}

double MaxDifference(const cv::Mat& got, const std::vector<double>& want) {
  EXPECT_EQ(got.total(), want.size());
  double worst = 0;
  for (std::size_t k = 0; k < std::min(got.total(), want.size()); ++k)
    worst = std::max(worst, std::abs(got.ptr<float>()[k] - want[k]));
  return worst;
}

// A tensor of the given shape with the same formula as Input.
cv::Mat Filled(const std::vector<int>& shape) {
  cv::Mat x(static_cast<int>(shape.size()), shape.data(), CV_32F);
  float* p = x.ptr<float>();
  for (std::size_t k = 0; k < x.total(); ++k)
    p[k] = static_cast<float>(std::sin(0.7 * k + 0.3) * (1 + k % 5));
  return x;
}

struct Operand {
  std::string labels;
  std::vector<int> shape;
  std::vector<double> values;  // row-major
};

Operand FromMat(const std::string& labels, const cv::Mat& m) {
  Operand o{labels, std::vector<int>(m.size.p, m.size.p + m.dims), {}};
  for (std::size_t k = 0; k < m.total(); ++k) o.values.push_back(m.ptr<float>()[k]);
  return o;
}

// Einsum by its definition, in double: every assignment of the labels, the operands' product
// added into the output element the output labels pick.
std::vector<double> EinsumByDefinition(const std::vector<Operand>& operands, const std::string& output) {
  std::map<char, int> size;
  for (const Operand& o : operands)
    for (std::size_t d = 0; d < o.labels.size(); ++d) size[o.labels[d]] = o.shape[d];
  std::string labels;
  for (const auto& [c, n] : size) labels += c;
  const auto offset = [&](const std::string& of, const std::map<char, int>& at) {
    std::size_t k = 0;
    for (char c : of) k = k * static_cast<std::size_t>(size[c]) + static_cast<std::size_t>(at.at(c));
    return k;
  };
  std::size_t out_total = 1, all = 1;
  for (char c : output) out_total *= static_cast<std::size_t>(size[c]);
  for (char c : labels) all *= static_cast<std::size_t>(size[c]);
  std::vector<double> out(out_total, 0.0);
  for (std::size_t k = 0; k < all; ++k) {
    std::map<char, int> at;
    std::size_t rest = k;
    for (std::size_t d = labels.size(); d-- > 0;) {
      at[labels[d]] = static_cast<int>(rest % static_cast<std::size_t>(size[labels[d]]));
      rest /= static_cast<std::size_t>(size[labels[d]]);
    }
    double product = 1.0;
    for (const Operand& o : operands) product *= o.values[offset(o.labels, at)];
    out[offset(output, at)] += product;
  }
  return out;
}

// A constant of the generators' formulas (float32, as stored).
Operand Formula(const std::string& labels, const std::vector<int>& shape, double (*f)(int, int, int)) {
  Operand o{labels, shape, {}};
  const int a = shape[0], b = shape.size() > 1 ? shape[1] : 1, c = shape.size() > 2 ? shape[2] : 1;
  for (int i = 0; i < a; ++i)
    for (int j = 0; j < b; ++j)
      for (int k = 0; k < c; ++k) o.values.push_back(static_cast<float>(f(i, j, k)));
  return o;
}

double EinsumError(const std::filesystem::path& model, const std::vector<int>& input_shape,
                   const std::vector<Operand>& constants_before, const std::string& input_labels,
                   const std::vector<Operand>& constants_after, const std::string& output,
                   int* rank = nullptr) {
  cv::dnn::Net net = pugs::io::ReadOnnxModel(model, "test");
  const cv::Mat x = Filled(input_shape);
  net.setInput(x);
  const cv::Mat y = net.forward();
  if (rank) *rank = y.dims;
  std::vector<Operand> operands = constants_before;
  operands.push_back(FromMat(input_labels, x));
  for (const Operand& o : constants_after) operands.push_back(o);
  return MaxDifference(y, EinsumByDefinition(operands, output));
}

}  // namespace

TEST(OnnxModel, EinsumMatchesItsDefinition) {
  // SAM's relative-position form with a constant, at two batch sizes in one net.
  const Operand r =
      Formula("hkc", {4, 6, 3}, [](int h, int k, int c) { return 0.1 * (h + 1) - 0.05 * k + 0.2 * c; });
  cv::dnn::Net net = pugs::io::ReadOnnxModel(kData / "einsum_rel_pos.onnx", "test");
  for (const int batch : {2, 1}) {
    const cv::Mat x = Filled({batch, 4, 5, 3});
    net.setInput(x);
    const cv::Mat y = net.forward();
    ASSERT_EQ(y.dims, 4);
    EXPECT_EQ(y.size[3], 6);
    EXPECT_LT(MaxDifference(y, EinsumByDefinition({FromMat("bhwc", x), r}, "bhwk")), 1e-5)
        << "batch " << batch;
  }
  // Two computed operands (the same input twice), a transposing sum over one operand, an
  // outer product with a constant vector.
  EXPECT_LT(EinsumError(kData / "einsum_two_computed.onnx", {3, 4, 3}, {}, "bij",
                        {FromMat("bkj", Filled({3, 4, 3}))}, "bik"),
            1e-5);
  int rank = 0;
  EXPECT_LT(EinsumError(kData / "einsum_reduce.onnx", {3, 3, 4}, {}, "bij", {}, "jb", &rank), 1e-5);
  EXPECT_EQ(rank, 2);
  EXPECT_LT(EinsumError(kData / "einsum_outer.onnx", {2, 2, 3}, {}, "abc",
                        {Formula("d", {4}, [](int d, int, int) { return d + 1.0; })}, "abcd"),
            1e-5);
  // The product read in the output's order, strided in the operands: a label inserted in the
  // middle (SAM's rel_w[:, :, :, None, :]) and an elementwise product.
  EXPECT_LT(EinsumError(kData / "einsum_outer_middle.onnx", {2, 2, 3}, {}, "abd",
                        {Formula("c", {4}, [](int c, int, int) { return c + 1.0; })}, "abcd"),
            1e-5);
  EXPECT_LT(EinsumError(kData / "einsum_hadamard.onnx", {2, 2, 3}, {}, "abc",
                        {FromMat("abc", Filled({2, 2, 3}))}, "abc"),
            1e-5);
}

TEST(OnnxModel, EinsumWithItsConstantFirstNeedsThePrepareScript) {
  // OpenCV 4.6 gives a layer its constant operands apart from the computed ones, so pugs'
  // Einsum takes the computed first: a constant-first export is refused with a message naming
  // the script, which moves the constant last.
  const Operand w = Formula("kc", {6, 3}, [](int k, int c, int) { return 0.3 * k - 0.2 * c + 0.1; });
#if CV_VERSION_MAJOR == 4 && CV_VERSION_MINOR <= 6
  try {
    cv::dnn::Net net = pugs::io::ReadOnnxModel(kData / "einsum_constant_first.onnx", "test");
    net.setInput(Filled({2, 4, 3}));
    net.forward();
    FAIL() << "no error";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("prepare_onnx_model.py"), std::string::npos) << e.what();
  }
#endif
  EXPECT_LT(EinsumError(kData / "einsum_constant_first_prepared.onnx", {2, 4, 3}, {w}, "bhc", {}, "bhk"),
            1e-5);
}

TEST(OnnxModel, LayerNormalizationOverTheLastAxisMatchesItsDefinition) {
  cv::dnn::Net net = pugs::io::ReadOnnxModel(kData / "layer_norm_last_axis.onnx", "test");
  std::vector<double> scale, bias;
  for (int i = 0; i < 8; ++i) {
    scale.push_back(0.5f + 0.1f * static_cast<float>(i));  // the generator's float32 values
    bias.push_back(0.05f * static_cast<float>(i) - 0.2f);
  }
  for (const int batch : {3, 1, 2}) {  // the shape changes between calls, as in the encoders
    const cv::Mat x = Input(batch, 5, 8);
    net.setInput(x);
    const cv::Mat y = net.forward();
    ASSERT_EQ(y.dims, 3);
    EXPECT_EQ(y.size[0], batch);
    EXPECT_LT(MaxDifference(y, LayerNormReference(x, 8, 1e-5, scale, bias).y), 2e-6) << "batch " << batch;
  }
}

TEST(OnnxModel, LayerNormalizationOverSeveralAxesWithoutBiasGivesItsStatistics) {
  cv::dnn::Net net = pugs::io::ReadOnnxModel(kData / "layer_norm_axis1_stats.onnx", "test");
  std::vector<double> scale;
  for (int c = 0; c < 3; ++c)
    for (int j = 0; j < 4; ++j) scale.push_back(static_cast<float>(1 + 0.25 * c - 0.1 * j));
  const cv::Mat x = Input(2, 3, 4);
  net.setInput(x);
  std::vector<cv::Mat> outs;
  net.forward(outs, std::vector<cv::String>{"Y", "Mean", "InvStdDev"});
  ASSERT_EQ(outs.size(), 3u);
  const Normalised want = LayerNormReference(x, 12, 1e-3, scale, {});
  EXPECT_LT(MaxDifference(outs[0], want.y), 2e-6);
  EXPECT_LT(MaxDifference(outs[1], want.mean), 2e-6);
  EXPECT_LT(MaxDifference(outs[2], want.inv_std), 2e-6);
}

TEST(OnnxModel, RegistersOnlyWhatThisOpenCvLacks) {
  pugs::io::RegisterOnnxOperators();
  pugs::io::RegisterOnnxOperators();  // idempotent
  const auto added = pugs::io::OnnxOperatorsAddedByPugs();
  EXPECT_LE(added.size(), 2u);
#if CV_VERSION_MAJOR == 4 && CV_VERSION_MINOR <= 6
  // Debian 12's OpenCV has neither a LayerNormalization nor an Einsum layer.
  EXPECT_EQ(added, (std::vector<std::string>{"LayerNormalization", "Einsum"}));
#endif
}

TEST(OnnxModel, BadFilesAreDataErrorsNamingTheFile) {
  try {
    pugs::io::ReadOnnxModel(kData / "missing.onnx", "image encoder");
    FAIL() << "no error";
  } catch (const pugs::DataError& e) {
    EXPECT_NE(std::string(e.what()).find("missing.onnx: no such image encoder model file"), std::string::npos)
        << e.what();
  }
  const auto garbage =
      std::filesystem::temp_directory_path() / ("pugs_onnx_garbage_" + std::to_string(::getpid()) + ".onnx");
  std::ofstream(garbage) << "not a protobuf at all";
  try {
    pugs::io::ReadOnnxModel(garbage, "SAM decoder");
    FAIL() << "no error";
  } catch (const pugs::DataError& e) {
    EXPECT_NE(std::string(e.what()).find(garbage.filename().string() +
                                         ": OpenCV " CV_VERSION " cannot import this SAM decoder model"),
              std::string::npos)
        << e.what();
  }
  std::filesystem::remove(garbage);
  EXPECT_THROW(pugs::io::ReadOnnxModel("", "text encoder"), pugs::OptionError);
}

namespace {

// A net of one InnerProduct layer as OpenCV 4.6's importer makes of MatMul / Gemm: constant
// weights [n, k] (and a bias) with `x` the input, or, without `weights`, the product of two
// computed inputs.
cv::Mat InnerProduct(const cv::Mat& x, const cv::Mat& weights, const cv::Mat& bias, int axis,
                     const cv::Mat& second = cv::Mat(), cv::dnn::LayerParams params = {}) {
  params.name = "product";
  params.type = "InnerProduct";
  params.set("axis", axis);
  params.set("bias_term", !bias.empty());
  if (!weights.empty()) {
    params.set("num_output", weights.rows);
    params.blobs.push_back(weights.clone());
    if (!bias.empty()) params.blobs.push_back(bias.clone());
  }
  cv::dnn::Net net;
  net.setInputsNames({"a", "b"});
  const int id = net.addLayer("product", "InnerProduct", params);
  net.connect(0, 0, id, 0);
  if (!second.empty()) net.connect(0, 1, id, 1);
  net.setPreferableBackend(cv::dnn::DNN_BACKEND_OPENCV);
  net.setInput(x, "a");
  if (!second.empty()) net.setInput(second, "b");
  return net.forward("product").clone();
}

cv::Mat Filled(std::vector<int> shape, double phase) {
  cv::Mat m(static_cast<int>(shape.size()), shape.data(), CV_32F);
  for (std::size_t k = 0; k < m.total(); ++k)
    m.ptr<float>()[k] = static_cast<float>(std::sin(0.37 * static_cast<double>(k) + phase) * 1.5);
  return m;
}

// The kernels' contract: each output is the bias plus the products in k order, one fused
// multiply-add each (std::fma in float gives the same bits).
float FmaChain(const float* a, std::size_t a_step, const float* w, std::size_t w_step, int k, float start) {
  float acc = start;
  for (int q = 0; q < k; ++q) acc = std::fma(a[q * a_step], w[q * w_step], acc);
  return acc;
}

std::vector<std::string> KernelsThisCpuRuns() {
  std::vector<std::string> kernels;
  for (const char* name : {"avx2", "avx512"}) {
    try {
      pugs::io::SetOnnxKernelIsa(name);
      kernels.emplace_back(name);
    } catch (const pugs::OptionError&) {
    }
  }
  return kernels;
}

struct RestoreKernelIsa {
  ~RestoreKernelIsa() { pugs::io::SetOnnxKernelIsa("auto"); }
};

// pugs' InnerProduct, Softmax and Permute over OpenCV's: each test runs every instruction set
// this CPU has (`kernels`) and leaves "auto" behind.
class PugsLayers : public ::testing::Test {
 protected:
  void SetUp() override {
#if !(CV_VERSION_MAJOR == 4 && CV_VERSION_MINOR == 6)
    GTEST_SKIP() << "pugs' layers are registered over OpenCV 4.6's only";
#endif
    pugs::io::RegisterOnnxOperators();
    pugs::io::SetOnnxMatmulPrecision("fp32");  // float kernels, whatever PUGS_ONNX_PRECISION says
    kernels = KernelsThisCpuRuns();
    if (kernels.empty()) GTEST_SKIP() << "this CPU has no AVX2 + FMA: OpenCV's own layers run";
  }
  void TearDown() override { pugs::io::SetOnnxKernelIsa("auto"); }

  std::vector<std::string> kernels;
};

}  // namespace

TEST_F(PugsLayers, InnerProductKernelsGiveEachOutputAsOneFusedMultiplyAddChain) {
  // Constant weights: row counts around the kernels' blocks (6 and 12 rows, 96 per task) and
  // output widths around their panels (16 and 32 columns), with and without a bias, on 2-D
  // and 3-D inputs (axis 2: the importer's MatMul of [B, L, K] by [K, N]).
  for (const std::string& kernel : kernels) {
    for (const auto& [rows, n, k] : std::vector<std::array<int, 3>>{
             {1, 1, 1}, {5, 17, 3}, {13, 32, 64}, {97, 33, 40}, {200, 70, 9}, {12, 16, 768}}) {
      for (const bool with_bias : {false, true}) {
        for (const int batch : {0, 2}) {  // 0: a 2-D input; else [batch, rows, k] with axis 2
          const cv::Mat weights = Filled({n, k}, 0.1);
          const cv::Mat bias = with_bias ? Filled({1, n}, 0.7) : cv::Mat();
          const cv::Mat x = batch ? Filled({batch, rows, k}, 0.4) : Filled({rows, k}, 0.4);
          pugs::io::SetOnnxKernelIsa(kernel);
          const cv::Mat got = InnerProduct(x, weights, bias, batch ? 2 : 1);
          pugs::io::SetOnnxKernelIsa("opencv");
          const cv::Mat opencv = InnerProduct(x, weights, bias, batch ? 2 : 1);
          ASSERT_EQ(got.total(), x.total() / k * n) << kernel;
          ASSERT_EQ(opencv.total(), got.total());
          std::size_t exact = 0, opencv_exact = 0;
          double worst_vs_opencv = 0;
          for (std::size_t r = 0; r < x.total() / k; ++r)
            for (int j = 0; j < n; ++j) {
              const float want = FmaChain(x.ptr<float>() + r * k, 1, weights.ptr<float>() + j * k, 1, k,
                                          with_bias ? bias.ptr<float>()[j] : 0.0f);
              exact += got.ptr<float>()[r * n + j] == want;
              opencv_exact += opencv.ptr<float>()[r * n + j] == want;
              worst_vs_opencv =
                  std::max(worst_vs_opencv,
                           double(std::abs(got.ptr<float>()[r * n + j] - opencv.ptr<float>()[r * n + j])));
            }
          EXPECT_EQ(exact, got.total()) << kernel << " rows " << rows << " n " << n << " k " << k;
          // OpenCV's layer sums in another order, so the two really are different code.
          if (k >= 64) {
            EXPECT_LT(opencv_exact, got.total()) << kernel << " k " << k;
          }
          EXPECT_LT(worst_vs_opencv, 1e-5 * std::sqrt(double(k)) * 4) << kernel;  // |terms| <= 2.25
        }
      }
    }
  }
}

TEST_F(PugsLayers, GemmFormsOtherThanTorchsStayWithOpenCvsLayer) {
  // torch exports Linear on 2-D inputs as Gemm(alpha = beta = 1, transB = 1): the kernels take
  // it; another alpha or transB = 0 is OpenCV's layer's to interpret, bit for bit.
  const cv::Mat weights = Filled({20, 12}, 0.1), bias = Filled({1, 20}, 0.7), x = Filled({9, 12}, 0.4);
  for (const std::string& kernel : kernels) {
    for (const auto& [alpha, trans_b] : std::vector<std::pair<float, int>>{{1.0f, 1}, {0.5f, 1}, {1.0f, 0}}) {
      cv::dnn::LayerParams gemm;
      gemm.set("alpha", alpha);
      gemm.set("beta", 1.0f);
      gemm.set("transB", trans_b);
      pugs::io::SetOnnxKernelIsa(kernel);
      const cv::Mat got = InnerProduct(x, weights, bias, 1, cv::Mat(), gemm);
      pugs::io::SetOnnxKernelIsa("opencv");
      const cv::Mat opencv = InnerProduct(x, weights, bias, 1, cv::Mat(), gemm);
      ASSERT_EQ(got.total(), opencv.total());
      if (alpha == 1.0f && trans_b == 1) {
        EXPECT_EQ(got.at<float>(3, 5), FmaChain(x.ptr<float>(3), 1, weights.ptr<float>(5), 1, 12,
                                                bias.at<float>(5)));  // the kernel's sum
        EXPECT_LT(cv::norm(got, opencv, cv::NORM_INF), 1e-5);
      } else {
        EXPECT_EQ(cv::norm(got, opencv, cv::NORM_INF), 0.0)
            << kernel << " alpha " << alpha << " transB " << trans_b;
      }
    }
  }
}

TEST_F(PugsLayers, InnerProductKernelsMultiplyTwoComputedTensorsSliceBySlice) {
  // [S..., m, n] x [S..., n, k] (attention's q k^T and its weights times v), against the
  // same chain and against OpenCV's own layer.
  for (const std::string& kernel : kernels) {
    for (const auto& [m, n, k] :
         std::vector<std::array<int, 3>>{{1, 1, 1}, {7, 5, 33}, {100, 64, 49}, {13, 40, 16}}) {
      const cv::Mat a = Filled({2, 3, m, n}, 0.2), b = Filled({2, 3, n, k}, 0.9);
      pugs::io::SetOnnxKernelIsa(kernel);
      const cv::Mat got = InnerProduct(a, cv::Mat(), cv::Mat(), 1, b);
      pugs::io::SetOnnxKernelIsa("opencv");
      const cv::Mat opencv = InnerProduct(a, cv::Mat(), cv::Mat(), 1, b);
      ASSERT_EQ(got.total(), std::size_t(6) * m * k) << kernel;
      ASSERT_EQ(opencv.total(), got.total());
      std::size_t exact = 0;
      double worst_vs_opencv = 0;
      for (int s = 0; s < 6; ++s)
        for (int i = 0; i < m; ++i)
          for (int j = 0; j < k; ++j) {
            const std::size_t at = (std::size_t(s) * m + i) * k + j;
            const float want = FmaChain(a.ptr<float>() + (std::size_t(s) * m + i) * n, 1,
                                        b.ptr<float>() + std::size_t(s) * n * k + j, k, n, 0.0f);
            exact += got.ptr<float>()[at] == want;
            worst_vs_opencv =
                std::max(worst_vs_opencv, double(std::abs(got.ptr<float>()[at] - opencv.ptr<float>()[at])));
          }
      EXPECT_EQ(exact, got.total()) << kernel << " m " << m << " n " << n << " k " << k;
      EXPECT_LT(worst_vs_opencv, 1e-4) << kernel;
    }
  }
}

namespace {

// float -> bfloat16 -> float, nearest even: the operands the bf16 products must use.
float Bf16(float x) {
  std::uint32_t bits;
  std::memcpy(&bits, &x, sizeof bits);
  bits = (bits + 0x7fffu + ((bits >> 16) & 1u)) & 0xffff0000u;
  std::memcpy(&x, &bits, sizeof bits);
  return x;
}

// Leaves the default precision (fp32) and instruction set behind.
struct RestoreMatmulPrecision {
  ~RestoreMatmulPrecision() {
    pugs::io::SetOnnxMatmulPrecision("fp32");
    pugs::io::SetOnnxKernelIsa("auto");
  }
};

}  // namespace

TEST_F(PugsLayers, Bf16InnerProductSumsBf16ProductsInFloat) {
  RestoreMatmulPrecision restore;
  try {
    pugs::io::SetOnnxMatmulPrecision("bf16");
  } catch (const pugs::OptionError& e) {
    GTEST_SKIP() << e.what();
  }
  pugs::io::SetOnnxKernelIsa("avx512");
  // Operands that bfloat16 holds exactly (eighths in [-4, 4]) and sums that float holds exactly:
  // the result must be the exact sum, bit for bit, whatever the order. Odd k (a zero-padded
  // pair), widths around the 32-column panels, rows around the 12-row blocks.
  const auto eighths = [](std::vector<int> shape, int phase) {
    cv::Mat m(static_cast<int>(shape.size()), shape.data(), CV_32F);
    for (std::size_t k = 0; k < m.total(); ++k)
      m.ptr<float>()[k] = static_cast<float>(static_cast<int>((k * 37 + phase) % 65) - 32) / 8.0f;
    return m;
  };
  for (const auto& [rows, n, k] :
       std::vector<std::array<int, 3>>{{1, 1, 1}, {5, 17, 3}, {13, 32, 64}, {97, 33, 41}, {25, 70, 768}}) {
    for (const bool with_bias : {false, true}) {
      const cv::Mat weights = eighths({n, k}, 3), x = eighths({2, rows, k}, 11);
      const cv::Mat bias = with_bias ? eighths({1, n}, 5) : cv::Mat();
      const cv::Mat got = InnerProduct(x, weights, bias, 2);
      ASSERT_EQ(got.total(), std::size_t(2) * rows * n);
      std::size_t exact = 0;
      for (int r = 0; r < 2 * rows; ++r)
        for (int j = 0; j < n; ++j) {
          double want = with_bias ? bias.ptr<float>()[j] : 0.0;
          for (int q = 0; q < k; ++q)
            want +=
                double(x.ptr<float>()[std::size_t(r) * k + q]) * weights.ptr<float>()[std::size_t(j) * k + q];
          exact += got.ptr<float>()[std::size_t(r) * n + j] == static_cast<float>(want);
        }
      EXPECT_EQ(exact, got.total()) << "rows " << rows << " n " << n << " k " << k;
    }
  }
  // Rounding, of the rows (the vector instruction) and of the weights (when packed): to
  // nearest, ties to even; subnormals to zero; a NaN stays NaN, the largest float rounds to inf.
  const std::vector<std::pair<float, float>> rounding = {{1.0f + 0x1p-8f, 1.0f},
                                                         {1.0f + 3 * 0x1p-8f, 1.0f + 0x1p-6f},
                                                         {1.0f + 0x1.8p-8f, 1.0f + 0x1p-7f},
                                                         {-2.0f - 0x1p-7f, -2.0f},
                                                         {1e-39f, 0.0f},
                                                         {3.4028235e38f, INFINITY}};
  for (const auto& [value, rounded] : rounding) {
    const cv::Mat one = (cv::Mat_<float>(1, 1) << 1.0f), v = (cv::Mat_<float>(1, 1) << value);
    EXPECT_EQ(InnerProduct(v, one, cv::Mat(), 1).at<float>(0), rounded) << "row value " << value;
    EXPECT_EQ(InnerProduct(one, v, cv::Mat(), 1).at<float>(0), rounded) << "weight " << value;
  }
  const cv::Mat one = (cv::Mat_<float>(1, 1) << 1.0f), nan = (cv::Mat_<float>(1, 1) << NAN);
  EXPECT_TRUE(std::isnan(InnerProduct(nan, one, cv::Mat(), 1).at<float>(0)));
  EXPECT_TRUE(std::isnan(InnerProduct(one, nan, cv::Mat(), 1).at<float>(0)));
  // Other values: the sum of the rounded operands' products within float's accumulation error,
  // and really not the float kernel's result.
  const cv::Mat weights = Filled({70, 768}, 0.1), x = Filled({30, 768}, 0.4), bias = Filled({1, 70}, 0.7);
  const cv::Mat got = InnerProduct(x, weights, bias, 1);
  pugs::io::SetOnnxMatmulPrecision("fp32");
  const cv::Mat fp32 = InnerProduct(x, weights, bias, 1);
  double worst = 0, largest_change = 0;
  for (int r = 0; r < 30; ++r)
    for (int j = 0; j < 70; ++j) {
      double want = bias.ptr<float>()[j], magnitude = std::abs(want);
      for (int q = 0; q < 768; ++q) {
        const double term =
            double(Bf16(x.ptr<float>()[r * 768 + q])) * Bf16(weights.ptr<float>()[j * 768 + q]);
        want += term;
        magnitude += std::abs(term);
      }
      worst = std::max(worst, std::abs(got.at<float>(r, j) - want) / (magnitude * 768 * 0x1p-24));
      largest_change = std::max(largest_change, double(std::abs(got.at<float>(r, j) - fp32.at<float>(r, j))));
    }
  EXPECT_LT(worst, 1.0);
  EXPECT_GT(largest_change, 1e-3);  // bfloat16's rounding: the float kernel's results differ
}

TEST(OnnxModel, MatmulPrecisionNamesAreCheckedAndBf16NeedsTheAvx512Layers) {
  RestoreMatmulPrecision restore;
  EXPECT_THROW(pugs::io::SetOnnxMatmulPrecision("fp16"), pugs::OptionError);
  pugs::io::SetOnnxMatmulPrecision("fp32");
  EXPECT_EQ(pugs::io::OnnxMatmulPrecision(), "fp32");
  try {
    pugs::io::SetOnnxMatmulPrecision("bf16");
  } catch (const pugs::OptionError& e) {
    EXPECT_NE(std::string(e.what()).find("AVX512-BF16"), std::string::npos) << e.what();
    return;  // this CPU has none
  }
  pugs::io::SetOnnxKernelIsa("avx512");
  EXPECT_EQ(pugs::io::OnnxMatmulPrecision(), "bf16");
  pugs::io::SetOnnxKernelIsa("avx2");
  EXPECT_EQ(pugs::io::OnnxMatmulPrecision(), "fp32");
  try {
    pugs::io::ReadOnnxModel("any.onnx", "image encoder");
    ADD_FAILURE() << "bf16 with the AVX2 layers was accepted";
  } catch (const pugs::OptionError& e) {
    EXPECT_NE(std::string(e.what()).find("AVX-512"), std::string::npos) << e.what();
  }
}

TEST(OnnxModel, KernelIsaNamesAreCheckedAndOpenCvStaysSelectable) {
  RestoreKernelIsa restore;
  EXPECT_THROW(pugs::io::SetOnnxKernelIsa("fast"), pugs::OptionError);
  pugs::io::SetOnnxKernelIsa("opencv");
  EXPECT_EQ(pugs::io::OnnxKernelIsa(), "opencv");
  pugs::io::SetOnnxKernelIsa("auto");
  const std::string chosen = pugs::io::OnnxKernelIsa();
  EXPECT_TRUE(chosen == "avx512" || chosen == "avx2" || chosen == "opencv") << chosen;
}

namespace {

// A net of one layer of `type` on `x`.
cv::Mat OneLayer(const std::string& type, cv::dnn::LayerParams params, const cv::Mat& x) {
  params.name = "layer";
  params.type = type;
  cv::dnn::Net net;
  net.addLayerToPrev("layer", type, params);
  net.setPreferableBackend(cv::dnn::DNN_BACKEND_OPENCV);
  net.setInput(x);
  return net.forward("layer").clone();
}

}  // namespace

TEST_F(PugsLayers, SoftmaxKernelsMatchTheDefinitionInDouble) {
  // Over the last axis, row lengths around the 8- and 16-lane vectors and SAM's 4096; rows
  // with the attention masks' float minimum (HF) and -inf, and one with a NaN, which must
  // come out NaN as a whole.
  for (const std::string& kernel : kernels) {
    for (const int n : {1, 7, 8, 16, 17, 33, 197, 4096}) {
      cv::Mat x = Filled({3, 4, n}, 0.3) * 20.0;  // values in [-30, 30]
      float* p = x.ptr<float>();
      for (int j = 0; j < n; j += 3) p[n + j] = -3.402823466e38f;  // row 1: masked entries
      for (int j = 1; j < n; j += 2) p[2 * n + j] = -INFINITY;     // row 2
      p[5 * n + n / 2] = NAN;                                      // row 5
      cv::dnn::LayerParams params;
      params.set("axis", 2);
      pugs::io::SetOnnxKernelIsa(kernel);
      const cv::Mat got = OneLayer("Softmax", params, x);
      ASSERT_EQ(got.total(), x.total());
      double worst = 0;
      for (int row = 0; row < 12; ++row) {
        const float* in = p + static_cast<std::size_t>(row) * n;
        const float* out = got.ptr<float>() + static_cast<std::size_t>(row) * n;
        if (row == 5) {
          for (int j = 0; j < n; ++j) EXPECT_TRUE(std::isnan(out[j])) << kernel << " n " << n << " j " << j;
          continue;
        }
        double top = -INFINITY, sum = 0;
        for (int j = 0; j < n; ++j) top = std::max(top, double(in[j]));
        // (double: the reference is exact where float's x - max is not)
        for (int j = 0; j < n; ++j) sum += std::exp(double(in[j]) - top);
        for (int j = 0; j < n; ++j) {
          const double want = std::exp(double(in[j]) - top) / sum;
          if (want < 1e-37) {
            EXPECT_LT(out[j], 1e-30f) << kernel;  // masked: nothing
            continue;
          }
          // In ulps (2^-23 relative): float's x - max is rounded to half an ulp of itself,
          // which exp turns into that much relative error; the rest is exp's and the sum's.
          const double allowed = 4.0 + std::abs(double(in[j]) - top);
          worst = std::max(worst, std::abs(out[j] - want) / want / 0x1p-23 / allowed);
        }
      }
      EXPECT_LT(worst, 1.0) << kernel << " n " << n;
    }
  }
  // Another axis goes to OpenCV's layer: its values exactly.
  const cv::Mat x = Filled({2, 5, 3}, 0.1);
  cv::dnn::LayerParams params;
  params.set("axis", 1);
  pugs::io::SetOnnxKernelIsa(kernels.back());
  const cv::Mat ours = OneLayer("Softmax", params, x);
  pugs::io::SetOnnxKernelIsa("opencv");
  EXPECT_EQ(cv::norm(ours, OneLayer("Softmax", params, x), cv::NORM_INF), 0.0);
}

TEST_F(PugsLayers, SigmoidKernelsMatchTheDefinitionInDouble) {
  // Lengths around the 8- and 16-lane vectors and past one task's 16,384 values; x over
  // [-120, 120] (exp(-|x|) never overflows), a NaN, and OpenCV's layer within rounding.
  for (const std::string& kernel : kernels) {
    for (const int n : {1, 7, 17, 33, (1 << 14) + 9}) {
      cv::Mat x = Filled({1, n}, 0.3) * 80.0;  // values in [-120, 120]
      x.ptr<float>()[n / 2] = NAN;
      cv::dnn::LayerParams params;
      pugs::io::SetOnnxKernelIsa(kernel);
      const cv::Mat got = OneLayer("Sigmoid", params, x);
      pugs::io::SetOnnxKernelIsa("opencv");
      const cv::Mat opencv = OneLayer("Sigmoid", params, x);
      ASSERT_EQ(got.total(), x.total());
      double worst = 0, worst_vs_opencv = 0;
      for (int j = 0; j < n; ++j) {
        const float in = x.ptr<float>()[j], out = got.ptr<float>()[j];
        if (std::isnan(in)) {
          EXPECT_TRUE(std::isnan(out)) << kernel;
          continue;
        }
        worst_vs_opencv = std::max(worst_vs_opencv, double(std::abs(out - opencv.ptr<float>()[j])));
        if (in < -80.0f) {  // exp's floor: about 1.8e-35 where the truth is smaller still
          EXPECT_LT(out, 2e-35f) << kernel << " x " << in;
          continue;
        }
        const double want = 1.0 / (1.0 + std::exp(-double(in)));
        worst = std::max(worst, std::abs(out - want) / want / 0x1p-23);
      }
      EXPECT_LT(worst, 4.0) << kernel << " n " << n;  // ulps
      EXPECT_LT(worst_vs_opencv, 1e-6) << kernel;
    }
  }
}

TEST_F(PugsLayers, PowerOfOneIsOpenCvsScaleAndShiftBitForBit) {
  // The importer's Mul / Div / Add by a scalar (power 1): scale x + shift, rounded as OpenCV's
  // layer rounds it; another power stays with OpenCV's layer. Past one task's 16,384 values.
  const cv::Mat x = Filled({3, (1 << 14) + 5}, 0.2) * 7.0;
  for (const auto& [power, scale, shift] :
       std::vector<std::array<float, 3>>{{1.0f, 1.702f, 0.0f}, {1.0f, 0.125f, -0.3f}, {2.0f, 0.5f, 1.0f}}) {
    cv::dnn::LayerParams params;
    params.set("power", power);
    params.set("scale", scale);
    params.set("shift", shift);
    pugs::io::SetOnnxKernelIsa(kernels.back());
    const cv::Mat got = OneLayer("Power", params, x);
    pugs::io::SetOnnxKernelIsa("opencv");
    const cv::Mat opencv = OneLayer("Power", params, x);
    ASSERT_EQ(got.total(), x.total());
    EXPECT_EQ(cv::norm(got, opencv, cv::NORM_INF), 0.0) << "power " << power << " scale " << scale;
    if (power == 1.0f) {
      const float product = scale * x.ptr<float>()[1234];
      EXPECT_EQ(got.ptr<float>()[1234], product + shift);
    }
  }
}

TEST_F(PugsLayers, PermuteGivesEveryElementAtItsPermutedIndex) {
  // SAM's 6-D window partition, the heads' 4-D split, k's transpose (the last axis moves) and
  // a 3-D rotation, against the index definition and OpenCV's own layer, bit for bit.
  const std::vector<std::pair<std::vector<int>, std::vector<int>>> cases = {
      {{2, 3, 4, 5, 2, 3}, {0, 1, 3, 2, 4, 5}},
      {{2, 7, 3, 5}, {0, 2, 1, 3}},
      {{2, 3, 65, 17}, {0, 1, 3, 2}},
      {{4, 6, 5}, {2, 0, 1}},
      {{3, 1, 130}, {1, 0, 2}}};
  for (const auto& [shape, order] : cases) {
    const cv::Mat x = Filled(shape, 0.5);
    cv::dnn::LayerParams params;
    params.set("order", cv::dnn::DictValue::arrayInt(order.data(), static_cast<int>(order.size())));
    pugs::io::SetOnnxKernelIsa(kernels.back());
    const cv::Mat got = OneLayer("Permute", params, x);
    pugs::io::SetOnnxKernelIsa("opencv");
    const cv::Mat opencv = OneLayer("Permute", params, x);
    ASSERT_EQ(got.total(), x.total());
    const int dims = static_cast<int>(shape.size());
    for (int i = 0; i < dims; ++i) ASSERT_EQ(got.size[i], shape[order[i]]);
    std::vector<int> index(dims, 0);  // over the output, last axis fastest
    std::size_t mismatches = 0;
    for (std::size_t k = 0; k < got.total(); ++k) {
      std::size_t source = 0;
      for (int a = 0; a < dims; ++a) {  // the input index: axis order[i] is output index i
        int at = 0;
        for (int i = 0; i < dims; ++i)
          if (order[i] == a) at = index[i];
        source = source * shape[a] + at;
      }
      mismatches += got.ptr<float>()[k] != x.ptr<float>()[source];
      for (int i = dims - 1; i >= 0; --i) {
        if (++index[i] < shape[order[i]]) break;
        index[i] = 0;
      }
    }
    EXPECT_EQ(mismatches, 0u);
    EXPECT_EQ(cv::norm(got, opencv, cv::NORM_INF), 0.0);
  }
}
