// pugs_masks: per-image sets of binary masks for the region-feature stage, from one of three
// providers: classic (offline OpenCV segmentation inside the alpha mask), import (outputs of
// SAM's automatic mask generator), onnx (SAM exported to ONNX, run through OpenCV DNN).
#include <memory>

#include "pugs/core/app.h"
#include "pugs/core/error.h"
#include "pugs/core/log.h"
#include "pugs/core/options.h"
#include "pugs/io/image.h"
#include "pugs/io/onnx_model.h"
#include "pugs/io/scene.h"
#include "pugs/masks/classic.h"
#include "pugs/masks/mask_set.h"
#include "pugs/masks/sam_import.h"
#include "pugs/masks/sam_onnx.h"

namespace {

struct MasksAppOptions {
  std::string provider = "classic";  ///< classic | import | onnx
  std::string import_path;           ///< Folder of SAM amg.py outputs (provider import).
  pugs::masks::ClassicOptions classic;
  pugs::masks::SamOnnxOptions onnx;
  bool Check() const {
    PUGS_CHECK_OPTION(provider == "classic" || provider == "import" || provider == "onnx",
                      "--provider must be classic, import or onnx");
    if (provider == "import") PUGS_CHECK_OPTION(!import_path.empty(), "--provider import needs --import PATH");
    if (provider != "import") PUGS_CHECK_OPTION(import_path.empty(), "--import is only for --provider import");
    if (provider == "onnx") {
      PUGS_CHECK_OPTION(!onnx.encoder.empty() && !onnx.decoder.empty(),
                        "--provider onnx needs --encoder and --decoder");
      if (!onnx.Check()) return false;
    }
    if (provider == "classic" && !classic.Check()) return false;
    return true;
  }
};

nlohmann::json ProviderOptions(const MasksAppOptions& o) {
  if (o.provider == "import") return {{"import", o.import_path}};
  if (o.provider == "onnx") {
    nlohmann::json options = {{"encoder", o.onnx.encoder},
                              {"decoder", o.onnx.decoder},
                              {"points_per_side", o.onnx.points_per_side},
                              {"pred_iou_thresh", o.onnx.pred_iou_thresh},
                              {"stability_score_thresh", o.onnx.stability_score_thresh},
                              {"stability_score_offset", o.onnx.stability_score_offset},
                              {"box_nms_thresh", o.onnx.box_nms_thresh},
                              {"min_mask_region_area", o.onnx.min_mask_region_area},
                              {"mask_threshold", o.onnx.mask_threshold},
                              {"image_size", o.onnx.image_size},
                              {"bgr", o.onnx.bgr}};
    // The layers SAM ran through: bf16 products move its embeddings by about 5e-3.
    options["onnx_layers"] = pugs::io::OnnxLayersInUse();
    return options;
  }
  return {{"alpha_threshold", o.classic.alpha_threshold},
          {"superpixel_size", o.classic.superpixel_size},
          {"blur_sigma", o.classic.blur_sigma},
          {"levels", o.classic.levels},
          {"colour_weight", o.classic.colour_weight},
          {"texture_weight", o.classic.texture_weight},
          {"min_area", o.classic.min_area},
          {"reference_side", o.classic.reference_side},
          {"object_mask", o.classic.object_mask}};
}

}  // namespace

int main(int argc, char** argv) {
  pugs::App app({"pugs_masks",
                 "Per-image binary masks (one PNG each plus index.json) from classic OpenCV segmentation, "
                 "imported SAM outputs, or SAM in ONNX through OpenCV DNN.",
                 "pugs_masks SCENE OUTDIR [--provider classic|import|onnx] [--import PATH] "
                 "[--encoder enc.onnx --decoder dec.onnx] [options]",
                 "pugs_masks samples/scenes/pugs_stool_0002 out/stool/masks"});
  std::string scene_path, outdir;
  MasksAppOptions options;
  auto& cli = app.cli();
  cli.add_option("scene", scene_path, "Scene folder (COLMAP or transforms.json); its frames give the images")
      ->required();
  cli.add_option("outdir", outdir, "Output folder (masks.json, <image stem>/index.json and NNN.png)")->required();
  cli.add_option("--provider", options.provider, "classic (offline default), import (SAM amg.py outputs), onnx")
      ->capture_default_str();
  cli.add_option("--import", options.import_path,
                 "Folder of SAM amg.py outputs: <stem>/metadata.csv + N.png, or <stem>.json (COCO RLE)");
  const std::string amg = "SAM automatic generator (onnx)";
  cli.add_option("--encoder", options.onnx.encoder, "SAM image-encoder ONNX (input image 1x3xSxS)")->group(amg);
  cli.add_option("--decoder", options.onnx.decoder, "SAM prompt-decoder ONNX (segment_anything/utils/onnx.py)")
      ->group(amg);
  cli.add_option("--points-per-side", options.onnx.points_per_side, "Prompt grid side")->capture_default_str()->group(amg);
  cli.add_option("--pred-iou-thresh", options.onnx.pred_iou_thresh, "Minimum predicted IoU")
      ->capture_default_str()->group(amg);
  cli.add_option("--stability-score-thresh", options.onnx.stability_score_thresh, "Minimum stability score")
      ->capture_default_str()->group(amg);
  cli.add_option("--stability-score-offset", options.onnx.stability_score_offset, "Logit offset of the stability score")
      ->capture_default_str()->group(amg);
  cli.add_option("--box-nms-thresh", options.onnx.box_nms_thresh, "Box IoU above which duplicates go")
      ->capture_default_str()->group(amg);
  cli.add_option("--min-mask-region-area", options.onnx.min_mask_region_area,
                 "Remove islands and holes smaller than this (pixels; 0 = off)")
      ->capture_default_str()->group(amg);
  cli.add_option("--mask-threshold", options.onnx.mask_threshold, "Mask logit threshold")->capture_default_str()->group(amg);
  cli.add_option("--image-size", options.onnx.image_size, "Encoder input side (longest image side resized to it)")
      ->capture_default_str()->group(amg);
  cli.add_flag("--bgr", options.onnx.bgr, "Feed the encoder B, G, R as the PUGS reference does (cv2.imread)")->group(amg);
  const std::string classic = "Classic segmentation";
  cli.add_option("--alpha-threshold", options.classic.alpha_threshold, "Object pixels: alpha >= this (0-1)")
      ->capture_default_str()->group(classic);
  cli.add_option("--superpixel-size", options.classic.superpixel_size, "SLICO superpixel size, pixels")
      ->capture_default_str()->group(classic);
  cli.add_option("--blur", options.classic.blur_sigma, "Gaussian blur sigma before measuring contrast (0 = none)")
      ->capture_default_str()->group(classic);
  cli.add_option("--levels", options.classic.levels, "Merge thresholds in Lab units, one mask level each")
      ->delimiter(',')->capture_default_str()->group(classic);
  cli.add_option("--colour-weight", options.classic.colour_weight, "Weight of the mean-colour difference")
      ->capture_default_str()->group(classic);
  cli.add_option("--texture-weight", options.classic.texture_weight, "Weight of the lightness-spread difference")
      ->capture_default_str()->group(classic);
  cli.add_option("--min-area", options.classic.min_area, "Smallest region written as a mask, pixels")
      ->capture_default_str()->group(classic);
  cli.add_option(
         "--reference-side", options.classic.reference_side,
         "--superpixel-size and --min-area are for images of this longer side; larger images scale "
         "them (size linearly, area squared) so the mask count does not grow with resolution (0 = never)")
      ->capture_default_str()
      ->group(classic);
  cli.add_flag("--object-mask", options.classic.object_mask, "Also write the whole object as a level-0 mask")
      ->group(classic);

  return app.Run(argc, argv, [&] {
    pugs::CheckOptions(options);
    pugs::TicToc load;
    pugs::LogHighlight("Loading " + scene_path + " ");
    const pugs::io::Scene scene = pugs::io::LoadScene(scene_path);
    if (scene.views.empty()) throw pugs::DataError(scene_path, "scene has no views");
    load.LogDone(scene.views.size(), "views");

    std::unique_ptr<pugs::masks::SamOnnxGenerator> sam;
    if (options.provider == "onnx") {
      pugs::TicToc models;
      pugs::LogHighlight("Loading " + options.onnx.encoder + " and " + options.onnx.decoder + " ");
      sam = std::make_unique<pugs::masks::SamOnnxGenerator>(options.onnx);
      models.LogDone(2, "models");
    }

    // Each image's masks are written to the staging folder as soon as they are made, so memory
    // holds one image's masks (hundreds of full-size masks each on 800x800 images).
    pugs::TicToc compute;
    pugs::LogHighlight("Masks (" + options.provider + ") ");
    std::size_t total = 0;
    bool warned_alpha = false;
    pugs::ProgressReporter progress("  images", scene.views.size());
    auto make = [&](std::size_t v) {
      const pugs::io::View& view = scene.views[v];
      pugs::masks::MaskSet set;
      if (options.provider == "import") {
        set = pugs::masks::ImportSamMasks(options.import_path, view.name, view.camera.width,
                                          view.camera.height);
      } else {
        const pugs::io::Image image = pugs::io::LoadViewImage(view);
        set.image = view.name;
        set.width = image.rgb.cols;
        set.height = image.rgb.rows;
        if (options.provider == "classic") {
          if (!image.has_alpha() && !warned_alpha) {
            pugs::LogWarn(view.image_path.string() + ": no alpha channel; the whole image is the object");
            warned_alpha = true;
          }
          set.masks = pugs::masks::ClassicMasks(image.rgb, image.alpha, options.classic);
        } else {
          set.masks = sam->Generate(image.rgb);
        }
        if (set.masks.empty()) pugs::LogWarn(view.name + ": no masks");
      }
      total += set.masks.size();
      progress.Update(v + 1, std::to_string(total) + " masks");
      // Thrown before masks.json is written: the staging folder goes, nothing is left.
      if (v + 1 == scene.views.size() && total == 0)
        throw pugs::DataError(scene_path, "no masks for any image (empty mask set); nothing written");
      return set;
    };
    pugs::masks::WriteMaskSets(outdir, scene.views.size(), make,
                               {{"provider", options.provider},
                                {"options", ProviderOptions(options)},
                                {"scene", scene_path},
                                {"tool", "pugs_masks " + pugs::VersionString()}});
    progress.Finish();
    compute.LogDone(total,
                    "masks in " + std::to_string(scene.views.size()) + " mask sets, written to " + outdir);
  });
}
