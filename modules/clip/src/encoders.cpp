#include "pugs/clip/encoders.h"

#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>

#include "pugs/core/atomic_file.h"
#include "pugs/core/error.h"
#include "pugs/core/log.h"
#include "pugs/core/options.h"
#include "pugs/io/onnx_model.h"

namespace pugs::clip {
namespace {

// The name OpenCV's ONNX importer gives the layer producing tensor `tensor`.
std::string LayerNameOf(const cv::dnn::Net& net, const std::string& tensor) {
  for (const auto& layer : net.getLayerNames()) {
    if (layer == tensor) return layer;
    const auto bang = layer.rfind('!');
    if (bang != std::string::npos && layer.substr(bang + 1) == tensor) return layer;
  }
  return "";
}

std::string ShortName(const std::string& layer) {
  const auto bang = layer.rfind('!');
  return bang == std::string::npos ? layer : layer.substr(bang + 1);
}

cv::Mat RunForward(cv::dnn::Net& net, const cv::Mat& blob, const std::string& input, const std::string& output) {
  io::QuietOpenCvLog quiet;
  net.setInput(blob, input);
  return net.forward(output);
}

}  // namespace

void PreprocessClipImage(const cv::Mat& rgb, int size, float* out) {
  if (rgb.empty() || rgb.channels() != 3) throw std::invalid_argument("PreprocessClipImage: needs a 3-channel image");
  cv::Mat image;
  if (rgb.depth() == CV_8U) rgb.convertTo(image, CV_32F, 1.0 / 255.0);
  else rgb.convertTo(image, CV_32F);
  // Shorter side to `size` (bicubic), then the centre crop, as open_clip's Resize + CenterCrop.
  const double scale = static_cast<double>(size) / std::min(image.cols, image.rows);
  const int w = std::max(size, static_cast<int>(std::lround(image.cols * scale)));
  const int h = std::max(size, static_cast<int>(std::lround(image.rows * scale)));
  cv::Mat resized;
  if (w == image.cols && h == image.rows) resized = image;
  else cv::resize(image, resized, cv::Size(w, h), 0, 0, cv::INTER_CUBIC);
  const int x0 = (w - size) / 2, y0 = (h - size) / 2;
  const std::size_t plane = static_cast<std::size_t>(size) * size;
  for (int y = 0; y < size; ++y) {
    const auto* row = resized.ptr<cv::Vec3f>(y0 + y) + x0;
    for (int x = 0; x < size; ++x) {
      for (int c = 0; c < 3; ++c) {
        // Bicubic overshoot is clipped to [0, 1], as PIL's 8-bit resize clips it.
        const float v = std::clamp(row[x][c], 0.0f, 1.0f);
        out[c * plane + static_cast<std::size_t>(y) * size + x] = (v - kClipMean[c]) / kClipStd[c];
      }
    }
  }
}

std::string ChooseOutput(const cv::dnn::Net& net, const std::string& name,
                         const std::vector<std::string>& preferred, const std::string& model) {
  if (!name.empty()) {
    const std::string layer = LayerNameOf(net, name);
    if (layer.empty()) throw DataError(model, "the model has no output or tensor named '" + name + "'");
    return layer;
  }
  const std::vector<std::string> outs = net.getUnconnectedOutLayersNames();
  if (outs.size() == 1) return outs[0];
  for (const auto& want : preferred)
    for (const auto& out : outs)
      if (ShortName(out).find(want) != std::string::npos) return out;
  std::string list;
  for (const auto& out : outs) list += (list.empty() ? "" : ", ") + ShortName(out);
  throw DataError(model, "several outputs (" + list + "): choose one with the output-name option");
}

bool ImageEncoderOptions::Check() const {
  PUGS_CHECK_OPTION_GE(input_size, 16);
  PUGS_CHECK_OPTION_GE(batch, 1);
  PUGS_CHECK_OPTION_LE(batch, 1024);
  return true;
}

ImageEncoder::ImageEncoder(const ImageEncoderOptions& options) : options_(options), batch_(options.batch) {
  CheckOptions(options_);
  net_ = io::ReadOnnxModel(options_.model, "image encoder");
  output_ = ChooseOutput(net_, options_.output_name, {"image_embeds", "image_features", "embeds"}, options_.model);
}

cv::Mat ImageEncoder::Forward(const std::vector<cv::Mat>& patches, std::size_t begin, std::size_t count) {
  const int s = options_.input_size;
  const int shape[] = {static_cast<int>(count), 3, s, s};
  cv::Mat blob(4, shape, CV_32F);
  const std::size_t per = 3ull * s * s;
  for (std::size_t k = 0; k < count; ++k) PreprocessClipImage(patches[begin + k], s, blob.ptr<float>() + k * per);
  cv::Mat out = RunForward(net_, blob, options_.input_name, output_);
  if (out.depth() != CV_32F || out.total() % count != 0)
    throw DataError(options_.model, "output '" + ShortName(output_) + "' has " + std::to_string(out.total()) +
                                        " values for " + std::to_string(count) + " images");
  // [N,E] or [N,1,E] (OpenCV 4.6 keeps a unit axis after some Gathers): one row per image.
  return out.reshape(1, static_cast<int>(count)).clone();
}

cv::Mat ImageEncoder::Encode(const std::vector<cv::Mat>& patches) {
  cv::Mat features;
  for (std::size_t begin = 0; begin < patches.size();) {
    const std::size_t count = std::min<std::size_t>(static_cast<std::size_t>(batch_), patches.size() - begin);
    cv::Mat rows;
    try {
      rows = Forward(patches, begin, count);
    } catch (const cv::Exception& e) {
      if (count == 1) throw DataError(options_.model, std::string("OpenCV DNN forward failed: ") + e.what());
      // Many exports fix the batch at 1 (or compute shapes OpenCV freezes at import).
      const std::string warning = options_.model + ": the model does not run at batch " + std::to_string(count) +
                                  " in OpenCV " + CV_VERSION + "; encoding one patch per forward";
      LogWarn(warning);
      warnings_.push_back(warning);
      batch_ = 1;
      continue;
    }
    if (dim_ == 0) dim_ = rows.cols;
    if (rows.cols != dim_) throw DataError(options_.model, "feature dimension changed between batches");
    features.push_back(rows);
    begin += count;
  }
  return features;
}

cv::Mat ReadNpyMatrix(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw DataError(path, "cannot open");
  char magic[8];
  if (!in.read(magic, 8) || std::memcmp(magic, "\x93NUMPY", 6) != 0) throw DataError(path, "not a .npy file");
  std::uint32_t header_len = 0;
  if (magic[6] == 1) {
    unsigned char b[2];
    in.read(reinterpret_cast<char*>(b), 2);
    header_len = b[0] | (b[1] << 8);
  } else if (magic[6] == 2 || magic[6] == 3) {
    unsigned char b[4];
    in.read(reinterpret_cast<char*>(b), 4);
    header_len = b[0] | (b[1] << 8) | (b[2] << 16) | (static_cast<std::uint32_t>(b[3]) << 24);
  } else {
    throw DataError(path, ".npy format version " + std::to_string(magic[6]) + " not supported");
  }
  std::string header(header_len, '\0');
  if (!in.read(header.data(), header_len)) throw DataError(path, "truncated .npy header");
  auto value_of = [&](const std::string& key) {
    const auto at = header.find("'" + key + "'");
    if (at == std::string::npos) throw DataError(path, ".npy header has no '" + key + "'");
    return header.substr(header.find(':', at) + 1);
  };
  const std::string descr = value_of("descr");
  if (descr.find("'<f4'") == std::string::npos && descr.find("'|f4'") == std::string::npos)
    throw DataError(path, ".npy must hold little-endian float32 ('<f4')");
  if (value_of("fortran_order").find("False") > 2) throw DataError(path, ".npy must be in C order");
  const std::string shape = value_of("shape");
  long rows = 0, cols = 0;
  if (std::sscanf(shape.c_str(), " (%ld, %ld)", &rows, &cols) != 2 || rows <= 0 || cols <= 0)
    throw DataError(path, ".npy must hold a 2-D array, shape " + shape.substr(0, shape.find(')') + 1));
  cv::Mat m(static_cast<int>(rows), static_cast<int>(cols), CV_32F);
  if (!in.read(reinterpret_cast<char*>(m.data), static_cast<std::streamsize>(m.total() * sizeof(float))))
    throw DataError(path, "truncated .npy data");
  if (!cv::checkRange(m)) throw DataError(path, ".npy holds non-finite values");
  return m;
}

bool TextEncoderOptions::Check() const {
  PUGS_CHECK_OPTION(!vocab.empty(), "the text encoder needs its BPE vocabulary (--vocab)");
  PUGS_CHECK_OPTION_GE(context_length, 3);
  return true;
}

TextEncoder::TextEncoder(const TextEncoderOptions& options)
    : options_(options), tokenizer_([&] {
        CheckOptions(options);
        return ClipTokenizer::FromMergesFile(options.vocab);
      }()) {
  if (!options_.token_embedding.empty()) {
    table_ = ReadNpyMatrix(options_.token_embedding);
    if (table_.rows != tokenizer_.vocab_size())
      throw DataError(options_.token_embedding, "table has " + std::to_string(table_.rows) + " rows; the vocabulary " +
                                                    options_.vocab + " has " + std::to_string(tokenizer_.vocab_size()) +
                                                    " ids");
  }
  net_ = io::ReadOnnxModel(options_.model, "text encoder");
  output_ = ChooseOutput(net_, options_.output_name, {"text_embeds", "text_features", "embeds"}, options_.model);
}

cv::Mat TextEncoder::Encode(const std::vector<std::string>& texts) {
  const int L = options_.context_length;
  cv::Mat features;
  for (const std::string& text : texts) {
    const std::vector<std::int64_t> ids = tokenizer_.Tokenize(text, L);
    const int eot_at = static_cast<int>(std::max_element(ids.begin(), ids.end()) - ids.begin());
    cv::Mat blob;
    if (table_.empty()) {
      // Ids as float: OpenCV 4.6 feeds float blobs; every id < 2^24 is exact.
      const int shape[] = {1, L};
      blob.create(2, shape, CV_32F);
      for (int t = 0; t < L; ++t) blob.ptr<float>()[t] = static_cast<float>(ids[static_cast<std::size_t>(t)]);
    } else {
      const int shape[] = {1, L, table_.cols};
      blob.create(3, shape, CV_32F);
      for (int t = 0; t < L; ++t)
        table_.row(static_cast<int>(ids[static_cast<std::size_t>(t)]))
            .copyTo(cv::Mat(1, table_.cols, CV_32F, blob.ptr<float>() + static_cast<std::size_t>(t) * table_.cols));
    }
    cv::Mat out;
    try {
      out = RunForward(net_, blob, options_.input_name, output_);
    } catch (const cv::Exception& e) {
      throw DataError(options_.model, std::string("OpenCV DNN forward failed: ") + e.what());
    }
    cv::Mat row;
    if (out.dims == 3 && out.size[0] == 1 && out.size[1] == L) {
      // Per-token output: CLIP pools at the end-of-text token (the highest id).
      row = cv::Mat(1, out.size[2], CV_32F, out.ptr<float>() + static_cast<std::size_t>(eot_at) * out.size[2]).clone();
    } else {
      row = out.reshape(1, 1).clone();
    }
    if (!features.empty() && row.cols != features.cols)
      throw DataError(options_.model, "feature dimension changed between texts");
    features.push_back(row);
  }
  return features;
}

TextFeatures ReadTextFeatures(const std::filesystem::path& path) {
  nlohmann::json doc;
  try {
    doc = nlohmann::json::parse(ReadTextFile(path));
  } catch (const nlohmann::json::exception& e) {
    throw DataError(path, std::string("not valid JSON: ") + e.what());
  }
  if (!doc.is_object() || !doc.contains("names") || !doc.contains("features") || !doc["names"].is_array() ||
      !doc["features"].is_array())
    throw DataError(path, "text features need {\"names\": [...], \"features\": [[...], ...]}");
  TextFeatures tf;
  const auto& names = doc["names"];
  const auto& rows = doc["features"];
  if (names.size() != rows.size())
    throw DataError(path, std::to_string(names.size()) + " names but " + std::to_string(rows.size()) + " feature rows");
  if (names.empty()) throw DataError(path, "no text features");
  for (std::size_t k = 0; k < names.size(); ++k) {
    if (!names[k].is_string()) throw DataError(path, "names[" + std::to_string(k) + "] is not a string");
    tf.names.push_back(names[k].get<std::string>());
    const auto& r = rows[k];
    if (!r.is_array() || r.empty()) throw DataError(path, "features[" + std::to_string(k) + "] is not a list of numbers");
    if (k == 0) tf.features.create(static_cast<int>(names.size()), static_cast<int>(r.size()), CV_32F);
    if (static_cast<int>(r.size()) != tf.features.cols)
      throw DataError(path, "features[" + std::to_string(k) + "] has " + std::to_string(r.size()) + " values, features[0] " +
                                std::to_string(tf.features.cols));
    double norm = 0.0;
    for (std::size_t j = 0; j < r.size(); ++j) {
      if (!r[j].is_number() || !std::isfinite(r[j].get<double>()))
        throw DataError(path, "features[" + std::to_string(k) + "][" + std::to_string(j) + "] is not a finite number");
      const float v = r[j].get<float>();
      tf.features.at<float>(static_cast<int>(k), static_cast<int>(j)) = v;
      norm += static_cast<double>(v) * v;
    }
    if (norm == 0.0) throw DataError(path, "features[" + std::to_string(k) + "] is all zeros");
  }
  return tf;
}

std::string TextFeaturesJson(const TextFeatures& features) {
  nlohmann::json doc;
  doc["names"] = features.names;
  nlohmann::json rows = nlohmann::json::array();
  for (int r = 0; r < features.features.rows; ++r) {
    nlohmann::json row = nlohmann::json::array();
    for (int c = 0; c < features.features.cols; ++c) row.push_back(features.features.at<float>(r, c));
    rows.push_back(std::move(row));
  }
  doc["features"] = std::move(rows);
  return doc.dump() + "\n";
}

}  // namespace pugs::clip
