#include "pugs/clip/clip_stage.h"

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <map>
#include <set>
#include <unordered_map>

#include "pugs/clip/material_probabilities.h"
#include "pugs/core/atomic_file.h"
#include "pugs/core/error.h"
#include "pugs/core/log.h"
#include "pugs/core/options.h"
#include "pugs/filters/material_fields.h"
#include "pugs/io/image.h"
#include "pugs/io/onnx_model.h"
#include "pugs/vlm/encoding.h"

namespace pugs::clip {
namespace {

std::string Lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  const auto b = s.find_first_not_of(" \t\r\n");
  const auto e = s.find_last_not_of(" \t\r\n");
  return b == std::string::npos ? "" : s.substr(b, e - b + 1);
}

// One usable (point, view) pair: the point and the top-left corner of its patch.
struct Pair {
  std::size_t point;
  int row, col;      // pixel of the projection
  int x0, y0;        // patch corner
};

enum class PairFit { kUsable, kBehindCamera, kPatchOutside };

// Whether point `pt` (index i) and `view` make a usable pair: in front of the camera, with the
// p x p patch around its projected pixel fully inside the image.
PairFit FitPair(const GaussianPoint& pt, std::size_t i, const io::View& view, int p, Pair* pair) {
  const io::Camera& cam = view.camera;
  const Eigen::Vector3d x = view.cam_from_world * Eigen::Vector3d(pt.x, pt.y, pt.z);
  if (!(x.z() > 0.0)) return PairFit::kBehindCamera;
  const Eigen::Vector2d uv = ProjectPinhole(x, cam.fx(), cam.fy(), cam.cx(), cam.cy());
  if (!uv.allFinite() || std::abs(uv.x()) > 1e7 || std::abs(uv.y()) > 1e7) return PairFit::kPatchOutside;
  const int col = static_cast<int>(std::floor(uv.x())), row = static_cast<int>(std::floor(uv.y()));
  const int x0 = col - p / 2, y0 = row - p / 2;
  if (x0 < 0 || y0 < 0 || x0 + p > cam.width || y0 + p > cam.height) return PairFit::kPatchOutside;
  *pair = {i, row, col, x0, y0};
  return PairFit::kUsable;
}

// The ground-truth part -> material names of a scene (ground_truth.json "parts").
std::map<int, std::string> ReadPartMaterials(const std::filesystem::path& path) {
  nlohmann::json doc;
  try {
    doc = nlohmann::json::parse(ReadTextFile(path));
  } catch (const nlohmann::json::exception& e) {
    throw DataError(path, std::string("not valid JSON: ") + e.what());
  }
  if (!doc.contains("parts") || !doc["parts"].is_array() || doc["parts"].empty())
    throw DataError(path, "no \"parts\" list (needed by --part-labels)");
  std::map<int, std::string> out;
  for (const auto& part : doc["parts"]) {
    if (!part.contains("part_id") || !part["part_id"].is_number_integer() || !part.contains("material") ||
        !part["material"].is_string())
      throw DataError(path, "each part needs an integer \"part_id\" and a \"material\" name");
    out[part["part_id"].get<int>()] = Lower(part["material"].get<std::string>());
  }
  return out;
}

}  // namespace

const char* ClipModeName(ClipMode mode) {
  switch (mode) {
    case ClipMode::kOnnx: return "onnx";
    case ClipMode::kPartLabels: return "part-labels";
    case ClipMode::kUniformFallback: break;
  }
  return "uniform-fallback";
}

bool ClipStageOptions::Check() const {
  PUGS_CHECK_OPTION_GE(patch, 2);
  PUGS_CHECK_OPTION_LE(patch, 4096);
  PUGS_CHECK_OPTION(temperature > 0.0 && std::isfinite(temperature), "temperature must be a positive number");
  PUGS_CHECK_OPTION_GE(max_views_per_point, 0);
  if (!image.Check()) return false;
  const bool text_model = !text.model.empty(), text_file = !text_features.empty();
  if (part_labels) {
    PUGS_CHECK_OPTION(image.model.empty() && !text_model && !text_file,
                      "--part-labels replaces CLIP: give no encoder or text features with it");
    return true;
  }
  PUGS_CHECK_OPTION(!(text_model && text_file), "give --text-encoder or --text-features, not both");
  PUGS_CHECK_OPTION(image.model.empty() || text_model || text_file,
                    "an image encoder needs a text side: --text-encoder with --vocab, or --text-features");
  PUGS_CHECK_OPTION(!image.model.empty() || (!text_model && !text_file),
                    "text features need an image encoder (--image-encoder)");
  PUGS_CHECK_OPTION(!text_model || !text.vocab.empty(), "--text-encoder needs its BPE vocabulary (--vocab)");
  PUGS_CHECK_OPTION(text_model || (text.vocab.empty() && text.token_embedding.empty()),
                    "--vocab and --token-embedding belong to --text-encoder");
  return true;
}

ClipMode ClipStageOptions::Mode() const {
  if (part_labels) return ClipMode::kPartLabels;
  return image.model.empty() ? ClipMode::kUniformFallback : ClipMode::kOnnx;
}

void CheckClipInputs(const ClipStageInputs& in, const std::string& visibility_path) {
  const std::size_t k = in.materials->materials.size();
  if (k == 0) throw DataError(in.materials_path, "no candidate materials: nothing to assign probabilities to");
  if (k > static_cast<std::size_t>(kMaxMaterials))
    throw DataError(in.materials_path, std::to_string(k) + " candidate materials; at most " +
                                           std::to_string(kMaxMaterials) + " fit GaussianPoint::mat_prob");
  if (in.visibility->views_of_point.size() != in.sources->size())
    throw DataError(visibility_path, "lists " + std::to_string(in.visibility->views_of_point.size()) +
                                         " points; the sources have " + std::to_string(in.sources->size()));
  std::set<std::string> names;
  for (const auto& v : in.scene->views) names.insert(v.name);
  for (const auto& v : in.visibility->views)
    if (!names.count(v)) throw DataError(visibility_path, "view '" + v + "' is not in the scene " + in.scene->root.string());
}

cv::Mat CandidateTextFeatures(const std::vector<std::string>& candidates, const ClipStageOptions& options,
                              cv::Mat* raw) {
  cv::Mat rows;
  if (!options.text_features.empty()) {
    const TextFeatures tf = ReadTextFeatures(options.text_features);
    for (const auto& name : candidates) {
      int found = -1;
      for (std::size_t k = 0; k < tf.names.size(); ++k)
        if (Lower(tf.names[k]) == Lower(name)) found = static_cast<int>(k);
      if (found < 0) throw DataError(options.text_features, "no features for candidate material '" + name + "'");
      rows.push_back(tf.features.row(found));
    }
  } else {
    TextEncoder encoder(options.text);
    std::vector<std::string> texts;
    for (const auto& name : candidates) texts.push_back(Lower(name));  // the bare name, no template
    rows = encoder.Encode(texts);
  }
  if (raw) *raw = rows.clone();
  return L2NormalizeRows(rows);
}

std::vector<std::size_t> EvenlySpacedSubset(std::size_t count, std::size_t cap) {
  std::vector<std::size_t> out;
  if (cap >= count) {
    for (std::size_t u = 0; u < count; ++u) out.push_back(u);
    return out;
  }
  // The middle of each of `cap` equal runs: distinct, increasing, symmetric.
  for (std::size_t j = 0; j < cap; ++j) out.push_back((2 * j + 1) * count / (2 * cap));
  return out;
}

ClipStageResult RunClipStage(const ClipStageInputs& in, const ClipStageOptions& options) {
  CheckOptions(options);
  ClipStageResult r;
  r.mode = options.Mode();
  for (const auto& m : in.materials->materials) r.candidates.push_back(m.name);
  const std::size_t n = in.sources->size(), K = r.candidates.size();
  const io::Scene& scene = *in.scene;

  cv::Mat text_unit;
  std::optional<ImageEncoder> encoder;
  if (r.mode == ClipMode::kOnnx) {
    TicToc timer;
    LogHighlight("Encoding " + std::to_string(K) + " material names ");
    text_unit = CandidateTextFeatures(r.candidates, options, &r.text_features);
    timer.LogDone(K, "text features");
    encoder.emplace(options.image);
  }
  std::map<int, std::string> part_materials;
  std::filesystem::path gt_path = scene.root / "ground_truth.json";
  if (r.mode == ClipMode::kPartLabels) part_materials = ReadPartMaterials(gt_path);

  // Pairs per view.
  std::unordered_map<std::string, std::size_t> scene_view;
  for (std::size_t v = 0; v < scene.views.size(); ++v) scene_view[scene.views[v].name] = v;
  std::vector<std::vector<std::size_t>> points_of_view(in.visibility->views.size());
  r.listed_views.assign(n, 0);
  r.used_views.assign(n, 0);
  const int p = options.patch;
  for (std::size_t i = 0; i < n; ++i) {
    const auto& listed = in.visibility->views_of_point[i];
    r.listed_views[i] = static_cast<int>(listed.size());
    r.pairs.listed += listed.size();
    std::vector<std::uint32_t> dropped;
    if (options.max_views_per_point > 0 &&
        listed.size() > static_cast<std::size_t>(options.max_views_per_point)) {
      // At most max_views_per_point of the usable views, evenly spaced in visibility.json's
      // order (views along a capture path: spread around the object); the unusable ones stay
      // listed so that they are counted as before.
      std::vector<std::uint32_t> usable;
      Pair unused{};
      for (auto v : listed)
        if (FitPair((*in.sources)[i], i, scene.views[scene_view.at(in.visibility->views[v])], p, &unused) ==
            PairFit::kUsable)
          usable.push_back(v);
      const std::size_t cap = static_cast<std::size_t>(options.max_views_per_point);
      if (usable.size() > cap) {
        std::vector<char> keep(usable.size(), 0);
        for (std::size_t u : EvenlySpacedSubset(usable.size(), cap)) keep[u] = 1;
        for (std::size_t u = 0; u < usable.size(); ++u)
          if (!keep[u]) dropped.push_back(usable[u]);
        r.pairs.over_cap += dropped.size();
      }
    }
    for (auto v : listed)
      if (std::find(dropped.begin(), dropped.end(), v) == dropped.end()) points_of_view[v].push_back(i);
  }

  cv::Mat sums;  // onnx: n x E feature sums
  std::vector<std::vector<double>> votes(r.mode == ClipMode::kPartLabels ? n : 0, std::vector<double>(K, 0.0));
  std::vector<cv::Mat> pending;
  std::vector<std::size_t> owners;
  std::set<std::string> unmatched;
  {
    // Progress in pairs, not views: the encoder's cost is per pair, and views hold very
    // different numbers of them.
    std::size_t pairs_to_do = 0;
    for (const auto& points : points_of_view) pairs_to_do += points.size();
    ProgressReporter progress(r.mode == ClipMode::kOnnx ? "Encoding patches" : "Projecting sources",
                              pairs_to_do);
    auto report = [&] {
      const PairCounts& c = r.pairs;
      progress.Update(c.used + c.behind_camera + c.patch_outside + c.background_label + c.not_a_candidate -
                      pending.size());
    };
    auto flush = [&] {
      if (pending.empty()) return;
      TicToc t;
      const cv::Mat rows = encoder->Encode(pending);
      r.encode_ms += t.TocMs();
      ++r.batches;
      if (sums.empty()) sums = cv::Mat::zeros(static_cast<int>(n), rows.cols, CV_32F);
      for (std::size_t k = 0; k < owners.size(); ++k)
        sums.row(static_cast<int>(owners[k])) += rows.row(static_cast<int>(k));
      pending.clear();
      owners.clear();
      report();
    };
    for (std::size_t vi = 0; vi < points_of_view.size(); ++vi) {
      report();
      if (points_of_view[vi].empty()) continue;
      const io::View& view = scene.views[scene_view.at(in.visibility->views[vi])];
      const io::Camera& cam = view.camera;
      std::vector<Pair> pairs;
      for (std::size_t i : points_of_view[vi]) {
        Pair pair{};
        switch (FitPair((*in.sources)[i], i, view, p, &pair)) {
          case PairFit::kBehindCamera:
            ++r.pairs.behind_camera;
            break;
          case PairFit::kPatchOutside:
            ++r.pairs.patch_outside;
            break;
          case PairFit::kUsable:
            pairs.push_back(pair);
            break;
        }
      }
      if (pairs.empty() || r.mode == ClipMode::kUniformFallback) {
        if (r.mode == ClipMode::kUniformFallback)
          for (const Pair& q : pairs) {
            ++r.used_views[q.point];
            ++r.pairs.used;
          }
        continue;
      }
      if (r.mode == ClipMode::kPartLabels) {
        const auto label_path = scene.root / "gt" / "part" / (std::filesystem::path(view.name).stem().string() + ".png");
        const cv::Mat labels = cv::imread(label_path.string(), cv::IMREAD_UNCHANGED);
        if (labels.empty()) throw DataError(label_path, "cannot read the part-label image (needed by --part-labels)");
        if (labels.type() != CV_8UC1 || labels.cols != cam.width || labels.rows != cam.height)
          throw DataError(label_path, "part labels must be 8-bit grey " + std::to_string(cam.width) + "x" +
                                          std::to_string(cam.height) + " (the view's size)");
        for (const Pair& q : pairs) {
          const int label = labels.at<unsigned char>(q.row, q.col);
          if (label == 0) {
            ++r.pairs.background_label;
            continue;
          }
          const auto part = part_materials.find(label);
          int k = -1;
          if (part != part_materials.end())
            for (std::size_t c = 0; c < K; ++c)
              if (Lower(r.candidates[c]) == part->second) k = static_cast<int>(c);
          if (k < 0) {
            ++r.pairs.not_a_candidate;
            unmatched.insert(part != part_materials.end() ? part->second : "part " + std::to_string(label));
            continue;
          }
          votes[q.point][static_cast<std::size_t>(k)] += 1.0;
          ++r.used_views[q.point];
          ++r.pairs.used;
        }
        continue;
      }
      // CLIP: RGB with white where alpha = 0 (the reference sets those pixels to 255).
      io::Image image = io::LoadViewImage(view);
      if (image.rgb.cols != cam.width || image.rgb.rows != cam.height)
        throw DataError(view.image_path, "image is " + std::to_string(image.rgb.cols) + "x" +
                                             std::to_string(image.rgb.rows) + ", its camera " +
                                             std::to_string(cam.width) + "x" + std::to_string(cam.height));
      if (image.has_alpha()) image.rgb.setTo(cv::Scalar(1.0, 1.0, 1.0), image.alpha == 0.0f);
      for (const Pair& q : pairs) {
        pending.push_back(image.rgb(cv::Rect(q.x0, q.y0, p, p)).clone());
        owners.push_back(q.point);
        ++r.used_views[q.point];
        ++r.pairs.used;
        if (static_cast<int>(pending.size()) >= options.image.batch) flush();
      }
    }
    if (pending.empty()) {
      report();
    } else {
      flush();  // reports
    }
  }
  r.not_candidate_materials.assign(unmatched.begin(), unmatched.end());
  if (encoder) {
    r.feature_dim = encoder->dim();
    r.batch_used = encoder->batch();
    for (const auto& w : encoder->warnings()) r.warnings.push_back(w);
    if (r.feature_dim && r.feature_dim != text_unit.cols)
      throw DataError(options.image.model, "image features have " + std::to_string(r.feature_dim) +
                                               " dimensions, the text features " + std::to_string(text_unit.cols));
  }

  // Probabilities of the points with pairs; then the fallback for the others.
  r.probabilities.assign(n, std::vector<float>(K, 0.0f));
  std::vector<double> mean(K, 0.0);
  std::size_t with_views = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (r.mode == ClipMode::kUniformFallback) {
      std::fill(r.probabilities[i].begin(), r.probabilities[i].end(), 1.0f / static_cast<float>(K));
      if (r.used_views[i] == 0) r.no_view_points.push_back(i);
      continue;
    }
    if (r.used_views[i] == 0) {
      r.no_view_points.push_back(i);
      continue;
    }
    std::vector<double> P(K);
    if (r.mode == ClipMode::kOnnx) {
      P = MaterialProbabilities(sums.row(static_cast<int>(i)), text_unit, options.temperature);
    } else {
      for (std::size_t k = 0; k < K; ++k) P[k] = votes[i][k] / r.used_views[i];
    }
    for (std::size_t k = 0; k < K; ++k) {
      r.probabilities[i][k] = static_cast<float>(P[k]);
      mean[k] += P[k];
    }
    ++with_views;
  }
  if (r.mode == ClipMode::kUniformFallback) {
    r.no_view_fallback = "uniform";
  } else {
    r.no_view_fallback = with_views ? "object-average" : "uniform";
    for (std::size_t i : r.no_view_points)
      for (std::size_t k = 0; k < K; ++k)
        r.probabilities[i][k] = with_views ? static_cast<float>(mean[k] / with_views) : 1.0f / static_cast<float>(K);
    if (!r.no_view_points.empty()) {
      const std::string w = std::to_string(r.no_view_points.size()) + " of " + std::to_string(n) +
                            " source points have no usable view; they get the " +
                            (with_views ? "mean probabilities of the others" : "uniform probabilities");
      LogWarn(w);
      r.warnings.push_back(w);
    }
    if (!r.not_candidate_materials.empty()) {
      std::string list;
      for (const auto& m : r.not_candidate_materials) list += (list.empty() ? "" : ", ") + m;
      const std::string w = std::to_string(r.pairs.not_a_candidate) + " pairs hit parts whose material is no candidate (" +
                             list + "); they were skipped";
      LogWarn(w);
      r.warnings.push_back(w);
    }
  }
  return r;
}

GaussianCloud ApplyClipResult(const GaussianCloud& sources, const ClipStageResult& result,
                              const vlm::MaterialsAnswer& materials) {
  // One rule for material, probabilities and property ranges, shared with propagation.
  GaussianCloud out = sources;
  for (std::size_t i = 0; i < out.size(); ++i) {
    const auto& P = result.probabilities[i];
    filters::SetMaterialProbabilities(out[i], std::vector<double>(P.begin(), P.end()), materials.materials);
  }
  return out;
}

std::string ClipReportJson(const ClipStageResult& r, const ClipStageOptions& options, const ClipReportFiles& files) {
  auto file = [](const std::string& path) -> nlohmann::json {
    if (path.empty()) return nullptr;
    return {{"path", path}, {"sha256", vlm::Sha256Hex(ReadTextFile(path))}};
  };
  nlohmann::json doc;
  doc["format"] = kClipReportFormat;
  doc["mode"] = ClipModeName(r.mode);
  doc["inputs"] = {{"sources", files.sources}, {"visibility", files.visibility}, {"scene", files.scene},
                   {"materials", files.materials}};
  doc["candidates"] = r.candidates;
  doc["options"] = {{"patch", options.patch},
                    {"temperature", options.temperature},
                    {"batch", options.image.batch},
                    {"max_views_per_point", options.max_views_per_point}};
  nlohmann::json models = nullptr;
  if (r.mode == ClipMode::kOnnx) {
    models = nlohmann::json::object();
    models["image_encoder"] = file(files.image_encoder);
    models["image_encoder"]["input_size"] = options.image.input_size;
    models["image_encoder"]["batch_used"] = r.batch_used;
    models["feature_dim"] = r.feature_dim;
    // The layers the encoders ran through: bf16 products move the features by about 3e-3.
    models["onnx_layers"] = io::OnnxLayersInUse();
    if (!files.text_features.empty()) {
      models["text_features"] = file(files.text_features);
    } else {
      models["text_encoder"] = file(files.text_encoder);
      models["vocab"] = file(files.vocab);
      models["token_embedding"] = file(files.token_embedding);
    }
  }
  doc["models"] = models;
  doc["part_labels"] = r.mode == ClipMode::kPartLabels ? file(files.ground_truth) : nlohmann::json(nullptr);
  doc["points"] = r.probabilities.size();
  doc["pairs"] = {{"listed", r.pairs.listed},
                  {"used", r.pairs.used},
                  {"behind_camera", r.pairs.behind_camera},
                  {"patch_outside_image", r.pairs.patch_outside},
                  {"background_label", r.pairs.background_label},
                  {"label_not_a_candidate", r.pairs.not_a_candidate},
                  {"over_view_cap", r.pairs.over_cap}};
  doc["views_per_point"] = {{"listed", r.listed_views}, {"used", r.used_views}};
  doc["no_view"] = {{"points", r.no_view_points.size()}, {"indices", r.no_view_points}, {"fallback", r.no_view_fallback}};
  std::vector<double> mean(r.candidates.size(), 0.0);
  for (const auto& P : r.probabilities)
    for (std::size_t k = 0; k < P.size(); ++k) mean[k] += P[k] / static_cast<double>(r.probabilities.size());
  doc["mean_probabilities"] = mean;
  doc["timing"] = {{"patches", r.mode == ClipMode::kOnnx ? r.pairs.used : 0},
                   {"batches", r.batches},
                   {"encode_ms", r.encode_ms},
                   {"ms_per_batch", r.batches ? r.encode_ms / static_cast<double>(r.batches) : 0.0}};
  doc["warnings"] = r.warnings;
  return doc.dump(1) + "\n";
}

}  // namespace pugs::clip
