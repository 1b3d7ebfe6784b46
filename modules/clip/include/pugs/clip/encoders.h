/// \file encoders.h
/// \brief CLIP image and text encoders as ONNX models run by OpenCV DNN, open_clip's image
/// preprocessing, and precomputed text features from a JSON file.
///
/// Image side: `ImageEncoder` takes RGB patches, preprocesses them as open_clip does (resize
/// the shorter side to 224 bicubic, centre crop 224, CLIP mean/std), runs them in batches of
/// N through the model (input `[N,3,224,224]`, output `[N,E]`), and falls back to one patch per
/// forward, with a warning, when the model does not run at batch N.
///
/// Text side: `TextEncoder` tokenises each name with ClipTokenizer and feeds the model one of
/// two input forms: the 77 token ids (`[1,77]`, as exported), or, with a token-embedding table
/// (`.npy`, `[vocab, width]` float32), the looked-up embeddings `[1,77,width]` (needed with
/// OpenCV 4.6, which cannot import a Gather on the id input; docs/clip.md). Outputs `[1,E]`
/// are used as they are; `[1,77,E]` (per-token, projected) is pooled at the end-of-text token
/// (the argmax id), as CLIP's text model pools.
#pragma once

#include <opencv2/core.hpp>
#include <opencv2/dnn.hpp>

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "pugs/clip/tokenizer.h"

namespace pugs::clip {

/// open_clip's OPENAI_DATASET_MEAN / OPENAI_DATASET_STD (RGB).
inline constexpr float kClipMean[3] = {0.48145466f, 0.4578275f, 0.40821073f};
inline constexpr float kClipStd[3] = {0.26862954f, 0.26130258f, 0.27577711f};

/// \brief open_clip's image preprocessing of one RGB image (CV_32FC3 in [0,1] or CV_8UC3):
/// resize so the shorter side is `size` (bicubic), centre crop `size` x `size`, normalise with
/// kClipMean/kClipStd; written channel-major (3 x size x size floats) to `out`.
void PreprocessClipImage(const cv::Mat& rgb, int size, float* out);

/// \brief Finds an output of `net`: `name` when given (the ONNX tensor name), else the only
/// output, else the first whose name contains one of `preferred`. Throws DataError naming
/// `model` and listing the outputs when it cannot choose.
std::string ChooseOutput(const cv::dnn::Net& net, const std::string& name,
                         const std::vector<std::string>& preferred, const std::string& model);

struct ImageEncoderOptions {
  std::string model;        ///< ONNX file.
  std::string input_name;   ///< Model input; "" = its only input.
  std::string output_name;  ///< Model output; "" = the only one, else image_embeds/image_features.
  int input_size = 224;     ///< Side of the square model input.
  int batch = 16;           ///< Patches per forward.
  bool Check() const;
};

class ImageEncoder {
 public:
  /// \brief Loads the model; throws DataError naming the file when OpenCV cannot import it.
  explicit ImageEncoder(const ImageEncoderOptions& options);
  /// \brief Features of `patches` (RGB, any size), one row each (CV_32F, not normalised).
  /// Runs ceil(n / batch) forwards.
  cv::Mat Encode(const std::vector<cv::Mat>& patches);
  /// \brief Feature dimension (known after the first Encode; 0 before).
  int dim() const { return dim_; }
  /// \brief The batch size in use: options.batch, or 1 after a fallback.
  int batch() const { return batch_; }
  const std::string& output_name() const { return output_; }
  /// \brief Warnings met so far (a batch fallback).
  const std::vector<std::string>& warnings() const { return warnings_; }

 private:
  cv::Mat Forward(const std::vector<cv::Mat>& patches, std::size_t begin, std::size_t count);
  ImageEncoderOptions options_;
  cv::dnn::Net net_;
  std::string output_;
  int batch_ = 1;
  int dim_ = 0;
  std::vector<std::string> warnings_;
};

/// \brief A float32 2-D array from a `.npy` file (format 1.0-3.0, little-endian `<f4`, C
/// order). Throws DataError naming the file for anything else.
cv::Mat ReadNpyMatrix(const std::filesystem::path& path);

struct TextEncoderOptions {
  std::string model;            ///< ONNX file.
  std::string vocab;            ///< BPE merges file (bpe_simple_vocab_16e6.txt.gz).
  std::string token_embedding;  ///< Optional `.npy` [vocab, width]: feed embeddings, not ids.
  std::string input_name;       ///< Model input; "" = its only input.
  std::string output_name;      ///< Model output; "" = the only one, else text_embeds/text_features.
  int context_length = kClipContextLength;
  bool Check() const;
};

class TextEncoder {
 public:
  /// \brief Loads vocabulary, table and model; throws DataError naming the file at fault
  /// (including a table whose row count differs from the vocabulary's id count).
  explicit TextEncoder(const TextEncoderOptions& options);
  /// \brief One feature row per text (CV_32F, not normalised).
  cv::Mat Encode(const std::vector<std::string>& texts);
  const ClipTokenizer& tokenizer() const { return tokenizer_; }
  const std::string& output_name() const { return output_; }

 private:
  TextEncoderOptions options_;
  ClipTokenizer tokenizer_;
  cv::Mat table_;
  cv::dnn::Net net_;
  std::string output_;
};

/// \brief Precomputed text features, `{"names": [...], "features": [[...], ...]}`.
struct TextFeatures {
  std::vector<std::string> names;
  cv::Mat features;  ///< CV_32F, one row per name.
};

/// \brief Reads and validates a text-features file (same count of names and rows, one
/// dimension, finite, non-zero rows); throws DataError naming the file.
TextFeatures ReadTextFeatures(const std::filesystem::path& path);

/// \brief The text-features document ReadTextFeatures reads: {"names": [...], "features":
/// [[...], ...]} (float32 values written to round-trip exactly).
std::string TextFeaturesJson(const TextFeatures& features);

}  // namespace pugs::clip
