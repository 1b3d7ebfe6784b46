// The ONNX path end to end on the project's tiny CLIP-shaped models (outputs against the
// generator's numpy reference), preprocessing, the .npy and text-features readers.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <sys/wait.h>

#include <unistd.h>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <string>
#include <utility>

#include "pugs/clip/encoders.h"
#include "pugs/core/atomic_file.h"
#include "pugs/core/error.h"
#include "pugs/io/onnx_model.h"

namespace pugs::clip {
namespace {

const std::filesystem::path kData = std::filesystem::path(PUGS_SOURCE_DIR) / "modules/clip/tests/data";

nlohmann::json Reference() { return nlohmann::json::parse(ReadTextFile(kData / "tiny_reference.json")); }

// A 224 x 224 RGB image whose CLIP normalisation is the generator's input formula for
// image b: x[c,i,j] = ((7b + 3c + 5i + 11j) mod 17) / 16 - 0.5.
cv::Mat FormulaImage(int b) {
  cv::Mat image(224, 224, CV_32FC3);
  for (int i = 0; i < 224; ++i)
    for (int j = 0; j < 224; ++j)
      for (int c = 0; c < 3; ++c) {
        const float x = ((7 * b + 3 * c + 5 * i + 11 * j) % 17) / 16.0f - 0.5f;
        image.at<cv::Vec3f>(i, j)[c] = x * kClipStd[c] + kClipMean[c];
      }
  return image;
}

// The features of the three formula images from `model` at `batch`: the largest difference
// from the reference's `want` ([3][8]), and the batch the encoder ended up using.
double WorstFeatureError(const std::string& model, int batch, const nlohmann::json& want, int* used_batch) {
  ImageEncoderOptions options;
  options.model = (kData / model).string();
  options.batch = batch;
  ImageEncoder encoder(options);
  const cv::Mat f = encoder.Encode({FormulaImage(0), FormulaImage(1), FormulaImage(2)});
  *used_batch = encoder.batch();
  EXPECT_EQ(f.rows, 3);
  EXPECT_EQ(f.cols, 8);
  if (f.rows != 3 || f.cols != 8) return std::numeric_limits<double>::infinity();
  EXPECT_EQ(encoder.dim(), 8);
  double worst = 0;
  for (int b = 0; b < 3; ++b)
    for (int e = 0; e < 8; ++e)
      worst = std::max(worst, std::abs(f.at<float>(b, e) - want[b][e].get<double>()));
  return worst;
}

TEST(PreprocessClipImage, NormalisesAndResizes) {
  std::vector<float> out(3 * 224 * 224);
  PreprocessClipImage(FormulaImage(1), 224, out.data());
  EXPECT_NEAR(out[0], ((7 + 0) % 17) / 16.0f - 0.5f, 1e-5);
  EXPECT_NEAR(out[224 * 224 + 5], ((7 + 3 + 55) % 17) / 16.0f - 0.5f, 1e-5);
  // A constant 56 x 56 patch (white) stays constant after the bicubic upscale.
  PreprocessClipImage(cv::Mat(56, 56, CV_32FC3, cv::Scalar(1, 1, 1)), 224, out.data());
  for (int c = 0; c < 3; ++c)
    EXPECT_NEAR(out[static_cast<std::size_t>(c) * 224 * 224 + 1000], (1.0f - kClipMean[c]) / kClipStd[c], 1e-5);
  // 8-bit input is scaled by 1/255; a non-square image is resized on its shorter side and
  // centre-cropped: the left and right thirds of a 3:1 image are cut off.
  cv::Mat wide(10, 30, CV_8UC3, cv::Scalar(0, 0, 0));
  wide(cv::Rect(10, 0, 10, 10)).setTo(cv::Scalar(255, 255, 255));
  PreprocessClipImage(wide, 224, out.data());
  EXPECT_NEAR(out[112 * 224 + 112], (1.0f - kClipMean[0]) / kClipStd[0], 1e-4);
  EXPECT_NEAR(out[112 * 224 + 20], (1.0f - kClipMean[0]) / kClipStd[0], 2e-2);
}

TEST(ImageEncoder, TinyModelMatchesReferenceAtEveryBatchSize) {
  int used = 0;
  for (int batch : {1, 2, 3, 16}) {
    EXPECT_LT(WorstFeatureError("tiny_image_encoder.onnx", batch, Reference()["image"]["features"], &used),
              2e-4)
        << batch;
    EXPECT_EQ(used, batch);  // no fallback: the tiny model runs at any batch
  }
}

TEST(ImageEncoder, Opset17LayerNormalizationModelMatchesReferenceAtEveryBatchSize) {
  // Every LayerNorm as the ONNX operator, as opset-17 exports write it (OpenCV 4.6 has no such
  // layer; pugs/io/onnx_model.h adds one).
  int used = 0;
  for (int batch : {1, 3}) {
    EXPECT_LT(WorstFeatureError("tiny_image_encoder_opset17.onnx", batch,
                                Reference()["image_opset17"]["features"], &used),
              2e-4)
        << batch;
    EXPECT_EQ(used, batch);
  }
}

TEST(ImageEncoder, TorchFormModelRunsOnceThroughPrepareOnnxModel) {
  // torch.onnx's opset-14 forms (LayerNorm's gamma Mul, the scale after the scores' MatMul):
  // OpenCV 4.6 refuses or miscomputes them, scripts/prepare_onnx_model.py rewrites them.
  const auto want = Reference()["image_torch_form"]["features"];
  int used = 0;
  for (int batch : {1, 3}) {
    EXPECT_LT(WorstFeatureError("torch_form_image_encoder_prepared.onnx", batch, want, &used), 2e-4) << batch;
    EXPECT_EQ(used, batch);
  }
  if (CV_VERSION_MAJOR == 4 && CV_VERSION_MINOR == 6) {
    double raw = 0;
    try {
      raw = WorstFeatureError("torch_form_image_encoder.onnx", 1, want, &used);
    } catch (const DataError&) {
      raw = std::numeric_limits<double>::infinity();  // refused: the gamma Mul fails at forward
    }
    EXPECT_GT(raw, 1e-2) << "OpenCV " CV_VERSION " now runs the raw form: update docs/clip.md";
  }
}

// Encoders written by torch.onnx itself (make_torch_exports.py: OpenAI CLIP's architecture
// with nn.MultiheadAttention and nn.LayerNorm, random weights), against torch's own outputs.
nlohmann::json TorchReference() {
  return nlohmann::json::parse(ReadTextFile(kData / "torch_export_reference.json"));
}

// The exports (file-name part, reference-key suffix): sequence-first attention (OpenAI CLIP)
// at opsets 14 and 17, batch-first attention (open_clip >= 2.21) at opset 17; also HF
// transformers' vision tower and text model (its causal mask built at run time).
constexpr std::pair<const char*, const char*> kTorchTextExports[] = {
    {"_opset14", ""}, {"_opset17", ""}, {"_batch_first_opset17", "_batch_first"}, {"_hf_opset14", "_hf"}};
constexpr std::pair<const char*, const char*> kTorchImageExports[] = {
    {"_opset14", ""}, {"_opset17", ""}, {"_batch_first_opset17", "_batch_first"}, {"_hf_opset14", "_hf"}};

TEST(ImageEncoder, TorchOnnxExportsRunThroughPrepareOnnxModel) {
  // The script makes torch.onnx's shape arithmetic (the attention's Reshape and Slice sizes,
  // the class token, HF's position embedding) static, so the prepared files give torch's
  // features at any batch size.
  const auto ref = TorchReference();
  for (const auto& [variant, layout] : kTorchImageExports) {
    const std::string stem = std::string("torch_export_image_encoder") + variant;
    const auto want = ref[std::string("image_features") + layout];
    int used = 0;
    // Batch 2 on three images changes the batch size within one net (2, then 1), as
    // pugs_clip's last batch does: OpenCV 4.6 broke on that with negative Slice axes.
    for (int batch : {1, 2, 3}) {
      EXPECT_LT(WorstFeatureError(stem + "_prepared.onnx", batch, want, &used), 2e-4)
          << stem << " batch " << batch;
      EXPECT_EQ(used, batch) << stem;  // no fallback to one patch per forward
    }
    if (CV_VERSION_MAJOR == 4 && CV_VERSION_MINOR == 6) {
      // As exported, OpenCV 4.6 refuses every variant (opset 14 at the LayerNorm's gamma,
      // opset 17 at the Identity aliases of shared weights; the class token's constant Add).
      double raw = 0;
      try {
        raw = WorstFeatureError(stem + ".onnx", 1, want, &used);
      } catch (const DataError&) {
        raw = std::numeric_limits<double>::infinity();
      }
      EXPECT_GT(raw, 1e-2) << "OpenCV " CV_VERSION " now runs " << stem << ".onnx: update docs/clip.md";
    }
  }
}

// scripts/prepare_onnx_model.py itself (needs python3-onnx, which only `scripts/setup.sh
// --models` installs): it reproduces the committed prepared files, refuses bad input with
// exit 1 or 2 and writes nothing then.
TEST(PrepareOnnxModel, ReproducesTheCommittedFilesAndRefusesBadInput) {
  // Debian's Python, where python3-onnx installs (a python3 earlier on PATH may lack it).
  const std::string python = std::filesystem::exists("/usr/bin/python3") ? "/usr/bin/python3" : "python3";
  if (std::system((python + " -c 'import onnx' >/dev/null 2>&1").c_str()) != 0)
    GTEST_SKIP() << "python3-onnx is not installed (scripts/setup.sh --models)";
  const std::filesystem::path root = PUGS_SOURCE_DIR;
  const std::string tool = python + " " + (root / "scripts/prepare_onnx_model.py").string() + " ";
  const auto dir =
      std::filesystem::temp_directory_path() / ("pugs_prepare_onnx_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::filesystem::path masks = root / "modules/masks/tests/data";
  const struct {
    std::filesystem::path raw, committed;
    std::string options;
  } cases[] = {
      {kData / "torch_form_image_encoder.onnx", kData / "torch_form_image_encoder_prepared.onnx", ""},
      {kData / "torch_form_text_encoder.onnx", kData / "torch_form_text_encoder_prepared.onnx", ""},
      {kData / "torch_export_image_encoder_opset14.onnx",
       kData / "torch_export_image_encoder_opset14_prepared.onnx", ""},
      {kData / "torch_export_text_encoder_opset14.onnx",
       kData / "torch_export_text_encoder_opset14_prepared.onnx", ""},
      {kData / "torch_export_text_encoder_opset17.onnx",
       kData / "torch_export_text_encoder_opset17_prepared.onnx", ""},
      {kData / "torch_export_image_encoder_batch_first_opset17.onnx",
       kData / "torch_export_image_encoder_batch_first_opset17_prepared.onnx", ""},
      {kData / "torch_export_text_encoder_batch_first_opset17.onnx",
       kData / "torch_export_text_encoder_batch_first_opset17_prepared.onnx", ""},
      {kData / "torch_export_image_encoder_hf_opset14.onnx",
       kData / "torch_export_image_encoder_hf_opset14_prepared.onnx", ""},
      {kData / "torch_export_text_encoder_hf_opset14.onnx",
       kData / "torch_export_text_encoder_hf_opset14_prepared.onnx", ""},
      {kData / "torch_export_clip_hf_opset14.onnx",
       kData / "torch_export_clip_hf_opset14_image_prepared.onnx", " --outputs image_embeds"},
      {kData / "torch_export_clip_hf_opset14.onnx", kData / "torch_export_clip_hf_opset14_text_prepared.onnx",
       " --outputs text_embeds --broadcast-input attention_mask=1"},
      {kData / "torch2_sdpa_attention.onnx", kData / "torch2_sdpa_attention_prepared.onnx", ""},
      {kData / "torch2_sdpa_attention_causal.onnx", kData / "torch2_sdpa_attention_causal_prepared.onnx", ""},
      {masks / "tiny_sam_encoder_official_ln2d.onnx", masks / "tiny_sam_encoder_official_ln2d_prepared.onnx",
       ""},
      {masks / "torch_export_sam_encoder.onnx", masks / "torch_export_sam_encoder_prepared.onnx", ""},
      {masks / "torch_export_mobile_sam_encoder.onnx",
       masks / "torch_export_mobile_sam_encoder_prepared.onnx", ""},
      {masks / "torch_export_sam_decoder.onnx", masks / "torch_export_sam_decoder_prepared.onnx",
       " --set-input has_mask_input=0 --set-dim num_points=2 --outputs iou_predictions,low_res_masks"},
      {root / "modules/io/tests/data/einsum_constant_first.onnx",
       root / "modules/io/tests/data/einsum_constant_first_prepared.onnx", ""},
      {masks / "tiny_sam_decoder_official_postprocess.onnx",
       masks / "tiny_sam_decoder_official_prepared.onnx",
       " --set-input has_mask_input=0 --outputs iou_predictions,low_res_masks"}};
  for (const auto& [raw, committed, options] : cases) {
    const auto out = dir / committed.filename();
    ASSERT_EQ(std::system((tool + raw.string() + " " + out.string() + options + " >/dev/null").c_str()), 0)
        << raw;
    EXPECT_EQ(ReadTextFile(out), ReadTextFile(committed))
        << committed << " is not what the script writes now";
  }
  // The text encoders' cut also writes their table beside the model.
  for (const char* table : {"torch_form_text_encoder_prepared_token_embedding.npy",
                            "torch_export_text_encoder_opset14_prepared_token_embedding.npy",
                            "torch_export_text_encoder_opset17_prepared_token_embedding.npy",
                            "torch_export_text_encoder_batch_first_opset17_prepared_token_embedding.npy",
                            "torch_export_text_encoder_hf_opset14_prepared_token_embedding.npy",
                            "torch_export_clip_hf_opset14_text_prepared_token_embedding.npy"})
    EXPECT_EQ(ReadTextFile(dir / table), ReadTextFile(kData / table)) << table;
  const auto status = [](const std::string& command) {
    const int rc = std::system((command + " 2>/dev/null >/dev/null").c_str());
    return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
  };
  EXPECT_EQ(status(tool), 2);
  EXPECT_EQ(status(tool + (dir / "missing.onnx").string() + " " + (dir / "a.onnx").string()), 1);
  const auto garbage = dir / "garbage.onnx";
  WriteTextAtomically(garbage, "not a protobuf at all");
  EXPECT_EQ(status(tool + garbage.string() + " " + (dir / "b.onnx").string()), 1);
  const std::string decoder = (masks / "tiny_sam_decoder_official_postprocess.onnx").string() + " ";
  EXPECT_EQ(status(tool + decoder + (dir / "a.onnx").string() + " --set-input has_mask_input"), 2);
  EXPECT_EQ(status(tool + decoder + (dir / "a.onnx").string() + " --outputs no_such_output"), 1);
  EXPECT_EQ(status(tool + decoder + (dir / "a.onnx").string() + " --set-input point_coords=0"),
            1);  // not fixed
  EXPECT_EQ(status(tool + decoder + (dir / "a.onnx").string() + " --set-dim num_points"), 2);
  EXPECT_EQ(status(tool + decoder + (dir / "a.onnx").string() + " --broadcast-input has_mask_input"), 2);
  EXPECT_EQ(status(tool + decoder + (dir / "a.onnx").string() + " --broadcast-input no_such_input=1"), 1);
  EXPECT_EQ(status(tool + decoder + (dir / "a.onnx").string() + " --set-dim no_such_dim=2"), 1);
  EXPECT_FALSE(std::filesystem::exists(dir / "a.onnx"));
  EXPECT_FALSE(std::filesystem::exists(dir / "b.onnx"));
  std::filesystem::remove_all(dir);
}

TEST(ImageEncoder, FallsBackToBatchOneWhenTheModelOnlyRunsThere) {
  // Class token by Shape/Expand, as real exports build it: OpenCV 4.6 runs it at batch 1 only.
  std::vector<cv::Mat> images = {FormulaImage(0), FormulaImage(1), FormulaImage(2)};
  ImageEncoderOptions options;
  options.model = (kData / "batch1_image_encoder.onnx").string();
  options.batch = 1;
  ImageEncoder one(options);
  const cv::Mat expected = one.Encode(images);
  EXPECT_TRUE(one.warnings().empty());
  options.batch = 3;
  ImageEncoder batched(options);
  const cv::Mat f = batched.Encode(images);
  if (batched.batch() == 3) GTEST_SKIP() << "this OpenCV runs the Expand class token at batch 3";
  EXPECT_EQ(batched.batch(), 1);
  ASSERT_EQ(batched.warnings().size(), 1u);
  EXPECT_NE(batched.warnings()[0].find("does not run at batch 3"), std::string::npos);
  ASSERT_EQ(f.rows, 3);
  EXPECT_EQ(cv::norm(f - expected, cv::NORM_INF), 0.0);
  EXPECT_GT(cv::norm(f.row(0) - f.row(1)), 0.0);  // the patches differ, so do their features
}

TEST(ImageEncoder, OutputNamesAndImportErrors) {
  ImageEncoderOptions options;
  options.model = (kData / "tiny_image_encoder.onnx").string();
  options.output_name = "image_features";
  EXPECT_NO_THROW(ImageEncoder{options});
  options.output_name = "no_such_tensor";
  EXPECT_THROW(ImageEncoder{options}, DataError);
  options.output_name.clear();
  options.model = (kData / "missing.onnx").string();
  EXPECT_THROW(ImageEncoder{options}, DataError);
  // A real export's text-side construct OpenCV 4.6 cannot import: the message names the
  // file and the node.
  options.model = (kData / "gather_on_ids.onnx").string();
  try {
    ImageEncoder encoder(options);
    GTEST_SKIP() << "this OpenCV imports a Gather on a graph input";
  } catch (const DataError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("gather_on_ids.onnx: OpenCV"), std::string::npos) << what;
    EXPECT_NE(what.find("Gather"), std::string::npos) << what;
    EXPECT_EQ(what.find('\n'), std::string::npos) << what;  // one line, with the way out
    EXPECT_NE(what.find("scripts/prepare_onnx_model.py"), std::string::npos) << what;
  }
  const auto garbage = std::filesystem::temp_directory_path() / ("pugs_clip_garbage_" + std::to_string(::getpid()) + ".onnx");
  WriteTextAtomically(garbage, "not a protobuf at all");
  options.model = garbage.string();
  EXPECT_THROW(ImageEncoder{options}, DataError);
  std::filesystem::remove(garbage);
}

TEST(TextEncoder, TinyModelOnTokenEmbeddingsMatchesReference) {
  const auto ref = Reference()["text"];
  TextEncoderOptions options;
  options.model = (kData / "tiny_text_encoder.onnx").string();
  options.vocab = (kData / "tiny_bpe_vocab.txt.gz").string();
  options.token_embedding = (kData / "tiny_token_embedding.npy").string();
  TextEncoder encoder(options);
  const auto texts = ref["texts"].get<std::vector<std::string>>();
  // The tokenizer gives the ids the reference was computed for.
  for (std::size_t r = 0; r < texts.size(); ++r) {
    const auto row = encoder.tokenizer().Tokenize(texts[r]);
    const auto want = ref["ids"][r].get<std::vector<std::int64_t>>();
    EXPECT_EQ(std::vector<std::int64_t>(row.begin(), row.begin() + static_cast<long>(want.size())), want);
  }
  const cv::Mat f = encoder.Encode(texts);
  ASSERT_EQ(f.rows, 2);
  ASSERT_EQ(f.cols, 8);
  for (int r = 0; r < 2; ++r)
    for (int e = 0; e < 8; ++e) EXPECT_NEAR(f.at<float>(r, e), ref["pooled"][r][e].get<float>(), 2e-4);
  // Upper case and extra spaces are the same text to CLIP.
  const cv::Mat g = encoder.Encode({"  WOOD "});
  EXPECT_NEAR(cv::norm(g.row(0) - f.row(1)), 0.0, 1e-6);
}

// The pooled features of the reference's two texts from a text model (on token embeddings
// from `table`, or on the ids when `table` is empty): the largest difference from `want` ([2][8]).
double WorstTextFeatureError(const std::string& model, const std::string& table, const nlohmann::json& want) {
  TextEncoderOptions options;
  options.model = (kData / model).string();
  options.vocab = (kData / "tiny_bpe_vocab.txt.gz").string();
  if (!table.empty()) options.token_embedding = (kData / table).string();
  TextEncoder encoder(options);
  const cv::Mat f = encoder.Encode(Reference()["text"]["texts"].get<std::vector<std::string>>());
  EXPECT_EQ(f.rows, 2);
  EXPECT_EQ(f.cols, 8);
  if (f.rows != 2 || f.cols != 8) return std::numeric_limits<double>::infinity();
  double worst = 0;
  for (int r = 0; r < 2; ++r)
    for (int e = 0; e < 8; ++e)
      worst = std::max(worst, std::abs(f.at<float>(r, e) - want[r][e].get<double>()));
  return worst;
}

TEST(TextEncoder, Opset17LayerNormalizationModelMatchesReference) {
  EXPECT_LT(WorstTextFeatureError("tiny_text_encoder_opset17.onnx", "tiny_token_embedding.npy",
                                  Reference()["text_opset17"]["pooled"]),
            2e-4);
}

TEST(TextEncoder, ExportFormModelRunsOnceCutByPrepareOnnxModel) {
  // open_clip's export form (a Gather of the table on the int64 ids, ArgMax/Range pooling):
  // OpenCV 4.6 cannot import it; scripts/prepare_onnx_model.py cuts it to the token-embedding
  // form, which gives the reference's pooled features.
  const auto ref = Reference();
  TextEncoderOptions options;
  options.vocab = (kData / "tiny_bpe_vocab.txt.gz").string();
  options.model = (kData / "torch_form_text_encoder.onnx").string();
  if (CV_VERSION_MAJOR == 4 && CV_VERSION_MINOR == 6) {
    EXPECT_THROW(TextEncoder{options}, DataError);
  }
  EXPECT_LT(WorstTextFeatureError("torch_form_text_encoder_prepared.onnx",
                                  "torch_form_text_encoder_prepared_token_embedding.npy",
                                  ref["text_torch_form"]["pooled"]),
            2e-4);
}

TEST(TextEncoder, TorchOnnxExportsRunCutByPrepareOnnxModel) {
  // torch.onnx's export of encode_text (the table's Gather on the ids, the advanced-indexing
  // pooling at the end of text): refused by OpenCV 4.6 as exported, in every variant; after
  // the script's cut, torch's pooled features.
  const auto ref = TorchReference();
  for (const auto& [variant, layout] : kTorchTextExports) {
    const std::string stem = std::string("torch_export_text_encoder") + variant;
    const auto want = ref[std::string("text_features") + layout];
    if (CV_VERSION_MAJOR == 4 && CV_VERSION_MINOR == 6) {
      TextEncoderOptions options;
      options.vocab = (kData / "tiny_bpe_vocab.txt.gz").string();
      options.model = (kData / (stem + ".onnx")).string();
      EXPECT_THROW(TextEncoder{options}, DataError) << stem;
    }
    EXPECT_LT(WorstTextFeatureError(stem + "_prepared.onnx", stem + "_prepared_token_embedding.npy", want),
              2e-4)
        << stem;
  }
}

TEST(PrepareOnnxModel, WholeHfClipModelRunsHalfByHalf) {
  // optimum's export of a whole CLIPModel (input_ids, pixel_values and attention_mask in;
  // logits, text_embeds and image_embeds out) is cut to its image half by --outputs
  // image_embeds and to its text half by --outputs text_embeds --broadcast-input
  // attention_mask=1. The image half keeps the L2 normalisation; the text half ends at the
  // projection. The all-ones mask gives what the texts' true masks gave torch: CLIP pools at
  // the end-of-text token, which attends to no padding.
  const auto ref = TorchReference();
  if (CV_VERSION_MAJOR == 4 && CV_VERSION_MINOR == 6) {
    ImageEncoderOptions whole;
    whole.model = (kData / "torch_export_clip_hf_opset14.onnx").string();
    EXPECT_THROW(ImageEncoder{whole}, DataError);  // as exported: run-time shapes, three inputs
  }
  int used = 0;
  for (int batch : {1, 2, 3}) {
    EXPECT_LT(WorstFeatureError("torch_export_clip_hf_opset14_image_prepared.onnx", batch,
                                ref["image_embeds_hf_clip"], &used),
              2e-5)
        << batch;
    EXPECT_EQ(used, batch);
  }
  EXPECT_LT(WorstTextFeatureError("torch_export_clip_hf_opset14_text_prepared.onnx",
                                  "torch_export_clip_hf_opset14_text_prepared_token_embedding.npy",
                                  ref["text_features_hf_clip"]),
            2e-4);
}

TEST(TextEncoder, TorchOnnxExportsRunAtAnyBatchAfterPrepareOnnxModel) {
  // pugs encodes one text per forward, but a prepared file is a model in its own right: two
  // token-embedding sequences in one forward give what each gives alone (HF's export needs
  // the sizes the script derives where ONNX's shape inference loses the batch).
  for (const auto& [variant, layout] : kTorchTextExports) {
    const std::string file = std::string("torch_export_text_encoder") + variant + "_prepared.onnx";
    cv::dnn::Net net = io::ReadOnnxModel(kData / file, "text encoder");
    const int shape[] = {2, 77, 16};
    cv::Mat both(3, shape, CV_32F);
    cv::RNG rng(7);
    rng.fill(both, cv::RNG::UNIFORM, -1.0, 1.0);
    net.setInput(both);
    const cv::Mat pair = net.forward().clone();
    ASSERT_EQ(pair.dims, 3) << file;
    ASSERT_EQ(pair.size[0], 2) << file;
    const std::size_t per_sample = pair.total() / 2;
    double worst = 0;
    for (int b = 0; b < 2; ++b) {
      const int one_shape[] = {1, 77, 16};
      net.setInput(cv::Mat(3, one_shape, CV_32F, both.ptr<float>() + b * 77 * 16).clone());
      const cv::Mat one = net.forward();
      ASSERT_EQ(one.total(), per_sample) << file;
      for (std::size_t k = 0; k < per_sample; ++k)
        worst =
            std::max(worst, double(std::abs(one.ptr<float>()[k] - pair.ptr<float>()[b * per_sample + k])));
    }
    EXPECT_LT(worst, 1e-5) << file;
  }
}

TEST(PrepareOnnxModel, Torch2ScaledDotProductAttentionRunsAfterTheScript) {
  // PyTorch >= 2 exports scaled_dot_product_attention with its scale computed from the query's
  // Shape (Sqrt of a Cast of a Slice) and, with is_causal, a Trilu/Where mask built at run
  // time: OpenCV 4.6 imports neither; the prepared files give numpy's values at any batch.
  const auto ref = Reference()["sdpa_attention"];
  for (const char* form : {"plain", "causal"}) {
    const std::string stem =
        std::string("torch2_sdpa_attention") + (form == std::string("causal") ? "_causal" : "");
    if (CV_VERSION_MAJOR == 4 && CV_VERSION_MINOR == 6) {
      EXPECT_THROW(io::ReadOnnxModel(kData / (stem + ".onnx"), "attention"), DataError) << stem;
    }
    cv::dnn::Net net = io::ReadOnnxModel(kData / (stem + "_prepared.onnx"), "attention");
    for (int batch : {1, 3, 2}) {  // 2 after 3: a batch-size change within one net
      const int shape[] = {batch, 6, 16};
      cv::Mat x(3, shape, CV_32F);
      for (int b = 0; b < batch; ++b)
        for (int t = 0; t < 6; ++t)
          for (int c = 0; c < 16; ++c) x.at<float>(b, t, c) = ((3 * b + 5 * t + 7 * c) % 11) / 10.0f - 0.5f;
      net.setInput(x);
      const cv::Mat y = net.forward();
      ASSERT_EQ(y.total(), x.total()) << stem << " batch " << batch;
      double worst = 0;
      for (int b = 0; b < batch; ++b)
        for (int t = 0; t < 6; ++t)
          for (int c = 0; c < 16; ++c)
            worst = std::max(
                worst, std::abs(y.ptr<float>()[(b * 6 + t) * 16 + c] - ref[form][b][t][c].get<double>()));
      EXPECT_LT(worst, 1e-5) << stem << " batch " << batch;
    }
  }
}

TEST(TextEncoder, TokenIdInputForm) {
  // Without a token-embedding table the ids themselves are the input (int64 in the file,
  // fed as float); the per-token output is pooled at the end-of-text position.
  EXPECT_LT(WorstTextFeatureError("ids_text_encoder.onnx", "", Reference()["text_ids_model"]["pooled"]),
            1e-5);
}

TEST(TextEncoder, TableMustMatchVocabulary) {
  const auto dir = std::filesystem::temp_directory_path() / ("pugs_clip_npy_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  // A valid .npy of the wrong row count (3 x 16).
  std::string header = "{'descr': '<f4', 'fortran_order': False, 'shape': (3, 16), }";
  while ((10 + header.size() + 1) % 64) header += ' ';
  header += '\n';
  std::string bytes = std::string("\x93NUMPY\x01\x00", 8);
  bytes += static_cast<char>(header.size() & 0xFF);
  bytes += static_cast<char>(header.size() >> 8);
  bytes += header + std::string(3 * 16 * 4, '\0');
  WriteTextAtomically(dir / "small.npy", bytes);
  EXPECT_EQ(ReadNpyMatrix(dir / "small.npy").rows, 3);
  TextEncoderOptions options;
  options.model = (kData / "tiny_text_encoder.onnx").string();
  options.vocab = (kData / "tiny_bpe_vocab.txt.gz").string();
  options.token_embedding = (dir / "small.npy").string();
  try {
    TextEncoder encoder(options);
    FAIL();
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("has 542 ids"), std::string::npos) << e.what();
  }
  WriteTextAtomically(dir / "bad.npy", "\x93NUMPY\x01\x00\x10\x00{'descr': '<f8'}");
  EXPECT_THROW(ReadNpyMatrix(dir / "bad.npy"), DataError);
  EXPECT_THROW(ReadNpyMatrix(dir / "missing.npy"), DataError);
  const cv::Mat table = ReadNpyMatrix(kData / "tiny_token_embedding.npy");
  EXPECT_EQ(table.rows, 542);
  EXPECT_EQ(table.cols, 16);
  std::filesystem::remove_all(dir);
}

TEST(ReadTextFeatures, GoodAndBadFiles) {
  const auto dir = std::filesystem::temp_directory_path() / ("pugs_clip_tf_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  WriteTextAtomically(dir / "ok.json", R"({"names": ["wood", "steel"], "features": [[1, 0, 0], [0, 2, 0]]})");
  const TextFeatures tf = ReadTextFeatures(dir / "ok.json");
  EXPECT_EQ(tf.names, (std::vector<std::string>{"wood", "steel"}));
  EXPECT_EQ(tf.features.rows, 2);
  EXPECT_FLOAT_EQ(tf.features.at<float>(1, 1), 2.0f);
  const std::vector<std::string> bad = {
      R"({"names": ["wood"], "features": [[1, 0], [0, 1]]})",    // count mismatch
      R"({"names": ["wood", "steel"], "features": [[1, 0], [1]]})",  // ragged
      R"({"names": ["wood"], "features": [[0, 0]]})",            // zero row
      R"({"names": [], "features": []})",                        // empty
      R"({"features": [[1]]})",                                  // no names
      R"({"names": ["wood"], "features": [["x"]]})",             // not a number
      "not json"};
  for (std::size_t k = 0; k < bad.size(); ++k) {
    WriteTextAtomically(dir / "bad.json", bad[k]);
    EXPECT_THROW(ReadTextFeatures(dir / "bad.json"), DataError) << k;
  }
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace pugs::clip
