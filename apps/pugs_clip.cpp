// pugs_clip: material probabilities of source points from CLIP patch features (ONNX image and
// text encoders through OpenCV DNN, or precomputed text features), from ground-truth part
// labels (--part-labels, a test mode), or uniform when no model is configured; writes
// OUTDIR/sources.pcd (mat_prob, material, property ranges) and OUTDIR/clip.json.
#include <opencv2/core.hpp>

#include <filesystem>

#include "pugs/clip/clip_stage.h"
#include "pugs/core/app.h"
#include "pugs/core/atomic_file.h"
#include "pugs/core/error.h"
#include "pugs/core/log.h"
#include "pugs/core/options.h"
#include "pugs/filters/source_visibility.h"
#include "pugs/io/gaussian_io.h"
#include "pugs/io/scene.h"
#include "pugs/vlm/materials.h"

int main(int argc, char** argv) {
  pugs::App app({"pugs_clip",
                 "Material probabilities of source points: CLIP patch features against the material names.",
                 "pugs_clip SOURCES SCENE MATERIALS OUTDIR [--image-encoder M.onnx] "
                 "[--text-encoder M.onnx --vocab bpe.txt.gz [--token-embedding E.npy] | --text-features F.json] "
                 "[--part-labels] [options]",
                 "pugs_clip out/sources.pcd scene/ out/materials.json out/clip --image-encoder clip_image.onnx "
                 "--text-features clip_text.json"});
  std::string sources_path, scene_path, materials_path, outdir, visibility_path;
  pugs::clip::ClipStageOptions options;
  auto& cli = app.cli();
  cli.add_option("sources", sources_path, "Source points (sources.pcd from pugs_sources)")->required();
  cli.add_option("scene", scene_path, "Scene folder or transforms.json (the views the sources were seen in)")->required();
  cli.add_option("materials", materials_path,
                 "materials.json (pugs_vlm) or a bare answer (reference_answer.json): the candidate "
                 "materials, at most 8")
      ->required();
  cli.add_option("outdir", outdir,
                 "Output folder (sources.pcd, clip.json; with --text-encoder also text_features.json, "
                 "the candidates' features in the --text-features form)")
      ->required();
  cli.add_option("--visibility", visibility_path, "visibility.json (default: the one beside SOURCES)");
  cli.add_option("--image-encoder", options.image.model, "CLIP image encoder, ONNX ([N,3,224,224] -> [N,E])");
  cli.add_option("--image-input", options.image.input_name, "Image encoder input name (default: its only input)");
  cli.add_option("--image-output", options.image.output_name,
                 "Image encoder output name (default: the only output, else image_embeds/image_features)");
  cli.add_option("--image-size", options.image.input_size, "Side of the image encoder's square input")
      ->capture_default_str();
  cli.add_option("--text-encoder", options.text.model,
                 "CLIP text encoder, ONNX (token ids [1,77], or embeddings [1,77,W] with --token-embedding)");
  cli.add_option("--vocab", options.text.vocab, "BPE merges file of the text encoder (bpe_simple_vocab_16e6.txt.gz)");
  cli.add_option("--token-embedding", options.text.token_embedding,
                 "Token-embedding table (.npy float32 [vocab, W]): feed the text encoder embeddings, not ids");
  cli.add_option("--text-input", options.text.input_name, "Text encoder input name (default: its only input)");
  cli.add_option("--text-output", options.text.output_name,
                 "Text encoder output name (default: the only output, else text_embeds/text_features)");
  cli.add_option("--text-features", options.text_features,
                 "Precomputed text features {\"names\": [...], \"features\": [[...]]} instead of a text encoder");
  cli.add_option("--patch", options.patch, "Patch side in pixels around each projection")->capture_default_str();
  cli.add_option("--temperature", options.temperature, "Softmax temperature T in P = softmax(cos / T)")
      ->capture_default_str();
  cli.add_option("--batch", options.image.batch, "Patches per image-encoder forward")->capture_default_str();
  cli.add_option("--max-views-per-point", options.max_views_per_point,
                 "Encode at most this many views per source point, evenly spaced in visibility.json's order "
                 "(0 = all, as the reference; each view is one image-encoder forward)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  cli.add_flag("--part-labels", options.part_labels,
               "Test mode: probabilities from the scene's gt/part labels and ground_truth.json instead of CLIP");

  return app.Run(argc, argv, [&] {
    pugs::CheckOptions(options);
    const std::filesystem::path out(outdir);
    if (std::filesystem::exists(out) && !std::filesystem::is_directory(out))
      throw pugs::OptionError("OUTDIR exists and is not a folder: " + outdir);
    if (app.threads() > 0) cv::setNumThreads(app.threads());
    if (visibility_path.empty())
      visibility_path = (std::filesystem::path(sources_path).parent_path() / "visibility.json").string();

    pugs::TicToc timer;
    pugs::LogHighlight("Loading " + sources_path);
    const pugs::GaussianCloud sources = pugs::io::LoadGaussians(sources_path);
    timer.LogDone(sources.size(), "points");
    if (sources.empty()) throw pugs::DataError(sources_path, "no source points");
    timer.Tic();
    pugs::LogHighlight("Loading " + visibility_path);
    const pugs::filters::SourceVisibility visibility = pugs::filters::ReadSourceVisibility(visibility_path);
    timer.LogDone(visibility.views.size(), "views");
    timer.Tic();
    pugs::LogHighlight("Loading " + scene_path);
    const pugs::io::Scene scene = pugs::io::LoadScene(scene_path);
    timer.LogDone(scene.views.size(), "views");
    const pugs::vlm::MaterialsAnswer materials = pugs::vlm::ReadMaterialsAnswer(materials_path);

    pugs::clip::ClipStageInputs inputs{&sources, &visibility, &scene, &materials, materials_path};
    pugs::clip::CheckClipInputs(inputs, visibility_path);
    const auto mode = options.Mode();
    if (mode == pugs::clip::ClipMode::kUniformFallback)
      pugs::LogWarn(
          "NO CLIP MODEL CONFIGURED (--image-encoder): every source point gets uniform probabilities over "
          "the " +
          std::to_string(materials.materials.size()) +
          " candidates (the object-level average); clip.json mode \"uniform-fallback\"");
    if (mode == pugs::clip::ClipMode::kPartLabels)
      pugs::LogWarn("--part-labels: probabilities come from the ground-truth part labels, not from CLIP (test mode)");

    timer.Tic();
    const pugs::clip::ClipStageResult result = pugs::clip::RunClipStage(inputs, options);
    timer.LogDone(result.pairs.used, "(point, view) pairs");
    if (result.pairs.over_cap)
      pugs::LogInfo("  " + std::to_string(result.pairs.over_cap) +
                    " usable pairs left out by --max-views-per-point " +
                    std::to_string(options.max_views_per_point));
    if (result.batches)
      pugs::LogInfo("  " + std::to_string(result.batches) + " image-encoder batches, " +
                    std::to_string(result.encode_ms / result.batches) + " ms per batch");
    pugs::LogInfo("  " + std::to_string(result.no_view_points.size()) + " points without a usable view (" +
                  result.no_view_fallback + ")");

    pugs::clip::ClipReportFiles files;
    files.sources = sources_path;
    files.visibility = visibility_path;
    files.scene = scene_path;
    files.materials = materials_path;
    files.image_encoder = options.image.model;
    files.text_encoder = options.text.model;
    files.vocab = options.text.vocab;
    files.token_embedding = options.text.token_embedding;
    files.text_features = options.text_features;
    if (mode == pugs::clip::ClipMode::kPartLabels) files.ground_truth = (scene.root / "ground_truth.json").string();
    const std::string report = pugs::clip::ClipReportJson(result, options, files);
    const pugs::GaussianCloud labelled = pugs::clip::ApplyClipResult(sources, result, materials);

    // The text encoder's features, in the form --text-features reads: to check an export
    // against features computed in Python, or to skip the text encoder next time.
    std::string text_features;
    if (mode == pugs::clip::ClipMode::kOnnx && options.text_features.empty())
      text_features = pugs::clip::TextFeaturesJson({result.candidates, result.text_features});

    // Everything is computed; write the cloud, then clip.json (the index) last.
    timer.Tic();
    pugs::LogHighlight("Writing " + outdir);
    pugs::WriteFolderAtomically(  // as a whole: never a cloud of one run beside another's clip.json
        out,
        [&](const std::filesystem::path& staging) {
          pugs::io::SaveGaussianPcd(staging / "sources.pcd", labelled);
          if (!text_features.empty())
            pugs::WriteTextAtomically(staging / "text_features.json", text_features);
          pugs::WriteTextAtomically(staging / "clip.json", report);
        },
        [](const std::string& name) {
          return name == "sources.pcd" || name == "clip.json" || name == "text_features.json";
        });
    timer.LogDone(labelled.size(), "points");
  });
}
