#include "pugs/io/onnx_model.h"

#include <opencv2/dnn/layer.hpp>
#include <opencv2/dnn/shape_utils.hpp>

#include <cmath>
#include <mutex>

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
    for (std::size_t o = 0; o < outer; ++o) {
      const float* row = in + o * inner;
      float* y = out + o * inner;
      double sum = 0.0;
      for (std::size_t i = 0; i < inner; ++i) sum += row[i];
      const double mean = sum / static_cast<double>(inner);
      double squares = 0.0;
      for (std::size_t i = 0; i < inner; ++i) squares += (row[i] - mean) * (row[i] - mean);
      const double inv_std = 1.0 / std::sqrt(squares / static_cast<double>(inner) + epsilon_);
      for (std::size_t i = 0; i < inner; ++i) {
        const double g = gamma[one_gamma ? 0 : i];
        const double b = beta ? beta[one_beta ? 0 : i] : 0.0;
        y[i] = static_cast<float>((row[i] - mean) * inv_std * g + b);
      }
      if (mean_out) mean_out[o] = static_cast<float>(mean);
      if (inv_std_out) inv_std_out[o] = static_cast<float>(inv_std);
    }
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

struct Operator {
  const char* name;
  cv::dnn::LayerFactory::Constructor create;
};
constexpr Operator kOperators[] = {{"LayerNormalization", &OnnxLayerNormalization::Create}};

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
    std::lock_guard<std::mutex> lock(registered_mutex);
    registered = std::move(added);
  });
}

std::vector<std::string> OnnxOperatorsAddedByPugs() {
  std::lock_guard<std::mutex> lock(registered_mutex);
  return registered;
}

cv::dnn::Net ReadOnnxModel(const std::filesystem::path& path, const std::string& what) {
  if (path.empty()) throw OptionError("no " + what + " model given");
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
    // The importer's message names the node it cannot handle; keep its first line.
    std::string message = e.what();
    const auto node = message.find("Node [");
    if (node != std::string::npos) message = message.substr(node);
    message = message.substr(0, message.find('\n', 200));
    throw DataError(
        path, std::string("OpenCV ") + CV_VERSION + " cannot import this " + what + " model: " + message);
  }
}

}  // namespace pugs::io
