// ONNX import through OpenCV DNN with pugs' layers for the operators OpenCV lacks
// (pugs/io/onnx_model.h), checked against a double-precision evaluation of the operator's
// definition. The models come from tests/data/make_onnx_models.py; their weights are formulas.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <fstream>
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

}  // namespace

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
  EXPECT_LE(added.size(), 1u);
#if CV_VERSION_MAJOR == 4 && CV_VERSION_MINOR <= 6
  // Debian 12's OpenCV has no LayerNormalization layer.
  ASSERT_EQ(added.size(), 1u);
  EXPECT_EQ(added[0], "LayerNormalization");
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
