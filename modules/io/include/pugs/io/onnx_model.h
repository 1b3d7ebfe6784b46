/// \file onnx_model.h
/// \brief Importing the user's ONNX models (CLIP encoders, SAM) through OpenCV DNN, with
/// pugs' own layers for the ONNX operators the installed OpenCV cannot create.
///
/// OpenCV 4.6 (Debian 12) has no `LayerNormalization` (ONNX opset 17, the form in which
/// PyTorch >= 2 and HF exports at opset 17 write every LayerNorm), so no transformer exported
/// that way imports, and no `Einsum` (SAM's image encoder: its decomposed relative positions).
/// RegisterOnnxOperators() registers a layer for each with cv::dnn::LayerFactory under the
/// ONNX name, which the importer uses for operators it does not know itself; where OpenCV
/// already creates the layer, nothing is registered and OpenCV's own is used. The Einsum layer
/// takes one or two operands without "..." and, since the importer hands a layer its constant
/// operands apart from the computed ones, the computed operands first
/// (scripts/prepare_onnx_model.py moves a constant first operand last).
///
/// With OpenCV 4.6 it also registers pugs' own InnerProduct (MatMul, Gemm), Softmax, Sigmoid,
/// Power (its linear form) and Permute layers over OpenCV's, which create them by the last
/// constructor registered: vector kernels chosen at run time (SetOnnxKernelIsa) that make a
/// ViT-B forward 5-6 times as fast on this project's 2-core machine; whatever they do not
/// cover goes to OpenCV's layer, which each wraps.
#pragma once

#include <opencv2/core/utils/logger.hpp>
#include <opencv2/dnn.hpp>

#include <filesystem>
#include <map>
#include <string>
#include <vector>

namespace pugs::io {

/// \brief Registers, once per process and thread-safely, a layer for each ONNX operator of
/// OnnxOperatorsAddedByPugs() that this OpenCV cannot create. ReadOnnxModel calls it; call it
/// before cv::dnn::readNetFromONNX to import such models elsewhere.
void RegisterOnnxOperators();

/// \brief The ONNX operators registered by RegisterOnnxOperators() (those this OpenCV lacks);
/// empty before it has run.
std::vector<std::string> OnnxOperatorsAddedByPugs();

/// \brief The instruction set of pugs' own layers, which RegisterOnnxOperators() registers
/// over OpenCV 4.6's (its InnerProduct computes each row as a matrix-vector product, its
/// Softmax and Sigmoid a scalar exp per value; see onnx_model.cpp), for layers
/// created from now on: "auto" (the widest of AVX-512 and AVX2 + FMA this CPU has, else
/// OpenCV's layers), "avx512", "avx2", or "opencv" (OpenCV's layers throughout). The default
/// comes from the environment variable PUGS_ONNX_ISA, else "auto". Throws OptionError for
/// another name or for instructions this CPU lacks. With another OpenCV than 4.6, always
/// "opencv".
void SetOnnxKernelIsa(const std::string& name);

/// \brief The instruction set in use: "avx512", "avx2" or "opencv".
std::string OnnxKernelIsa();

/// \brief The operands of pugs' InnerProduct layers' products by constant weights (every
/// projection and MLP of a transformer), for layers created from now on: "fp32" (the
/// default), or "bf16": weights and inputs rounded to bfloat16 (nearest even), their products
/// summed in float by AVX512-BF16's vdpbf16ps (a ViT-B/16 1.6 times as fast here), the packed
/// weights half the size; a ViT-B's features move by about 3e-3 relative (the reference runs CLIP under
/// fp16 autocast: 4e-4). Products of two computed tensors (attention) stay in float. The
/// default comes from the environment variable PUGS_ONNX_PRECISION, else "fp32". Throws
/// OptionError for another name or for a CPU without AVX512-BF16; ReadOnnxModel throws it when
/// bf16 is asked for without the AVX-512 layers (SetOnnxKernelIsa).
void SetOnnxMatmulPrecision(const std::string& name);

/// \brief "bf16" where new InnerProduct layers compute in bfloat16, else "fp32".
std::string OnnxMatmulPrecision();

/// \brief What new layers run with, as the stages record it (clip.json, masks.json):
/// {"kernels": OnnxKernelIsa(), "matmul_precision": OnnxMatmulPrecision()}.
std::map<std::string, std::string> OnnxLayersInUse();

/// \brief Imports the ONNX model `path` for OpenCV's CPU backend, after RegisterOnnxOperators().
/// `what` names the model in messages ("image encoder"). Throws DataError naming the file when
/// it does not exist, when OpenCV cannot import it (with the importer's message from the node
/// it stopped at), or when the network is empty.
cv::dnn::Net ReadOnnxModel(const std::filesystem::path& path, const std::string& what);

/// \brief Silences OpenCV's log while in scope: OpenCV DNN logs its own [ERROR] lines before
/// it throws, and callers report the exception themselves.
class QuietOpenCvLog {
 public:
  QuietOpenCvLog() : previous_(cv::utils::logging::setLogLevel(cv::utils::logging::LOG_LEVEL_SILENT)) {}
  ~QuietOpenCvLog() { cv::utils::logging::setLogLevel(previous_); }
  QuietOpenCvLog(const QuietOpenCvLog&) = delete;
  QuietOpenCvLog& operator=(const QuietOpenCvLog&) = delete;

 private:
  cv::utils::logging::LogLevel previous_;
};

}  // namespace pugs::io
