// ONNX import through OpenCV DNN with pugs' layers for the operators OpenCV lacks
// (pugs/io/onnx_model.h), checked against a double-precision evaluation of the operator's
// definition. The models come from tests/data/make_onnx_models.py; their weights are formulas.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <string>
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
