// filters_measure: the measurements of docs/filters.md on a shipped sample (not a pipeline
// stage; built on request: `cmake --build B --target filters_measure`).
//
//   filters_measure SAMPLE_DIR GAUSSIANS [FEATURE_GAUSSIANS] [OUT.json]
//
// 1. Visibility: sources as pugs_sources samples them; per (source, view) pair, our filter in
//    each mode against ground-truth visibility from the sample's gt/depth maps (the source's
//    camera z at most the same tolerance behind the GT depth at the pixel containing its
//    projection; one-sided, as the occlusion test).
// 2. Propagation accuracy with the ground-truth material assignment substituted for CLIP
//    (OUR HARNESS, not pugs_clip --part-labels): each source's probabilities = its votes over the
//    views that see it (rendered-depth mode) of the gt/part label at its projected pixel, mapped
//    part -> material (ground_truth.json) -> candidate index (reference_answer.json, by name);
//    then MaterialPropagation (the code pugs_propagate runs) with softmax / argmax / knn; the
//    truth of each target Gaussian is the part of its nearest mesh triangle
//    (io::NearestTriangleParts).
//
//   filters_measure --accuracy SAMPLE_DIR PROPAGATED_GAUSSIANS MATERIALS_JSON
//
//   filters_measure ... --label-noise F1,F2,...
//
//    also repeats 2 with each fraction F of the labelled sources given a wrong label instead
//    (one-hot on a uniformly drawn other material of the object, fixed seed): the noisy source
//    labels of a real CLIP run, which propagation has to outvote.
//
// 3. The same per-Gaussian accuracy of any propagated cloud (pugs_propagate's gaussians.pcd,
//    e.g. after pugs_clip --part-labels), over the Gaussians that have a material.
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <map>
#include <random>
#include <sstream>

#include "pugs/core/atomic_file.h"
#include "pugs/core/error.h"
#include "pugs/core/log.h"
#include "pugs/filters/material_propagation.h"
#include "pugs/filters/rendered_depth.h"
#include "pugs/filters/source_sampler.h"
#include "pugs/filters/visibility_filter.h"
#include "pugs/io/gaussian_io.h"
#include "pugs/io/image.h"
#include "pugs/io/mesh.h"
#include "pugs/io/scene.h"
#include "pugs/vlm/materials.h"

namespace fs = std::filesystem;
namespace pf = pugs::filters;
using nlohmann::json;

namespace {

struct Mode {
  std::string name;
  pf::OcclusionTest test;
  pf::DepthEstimator estimator;
  double min_alpha;
  double min_opacity = 0.0;
  double ray_sigmas = 0.0;  ///< Extra per-point tolerance: this many RayStdDev.
};

}  // namespace

// Accuracy of a propagated cloud against the nearest mesh triangle's part material.
int Accuracy(const fs::path& sample, const fs::path& propagated, const fs::path& materials_path) {
  const json truth = json::parse(pugs::ReadTextFile(sample / "ground_truth.json"));
  const auto materials = pugs::vlm::ReadMaterialsAnswer(materials_path).materials;
  std::map<int, int> candidate_of_part;
  for (const auto& part : truth.at("parts")) {
    const std::string name = part.at("material").get<std::string>();
    for (std::size_t c = 0; c < materials.size(); ++c)
      if (materials[c].name == name) candidate_of_part[part.at("part_id").get<int>()] = static_cast<int>(c);
  }
  const pugs::GaussianCloud cloud = pugs::io::LoadGaussians(propagated);
  const pugs::io::TriangleMesh mesh = pugs::io::LoadTriangleMesh(sample / "mesh.ply");
  std::vector<Eigen::Vector3d, Eigen::aligned_allocator<Eigen::Vector3d>> centres;
  for (const auto& p : cloud) centres.emplace_back(p.x, p.y, p.z);
  const std::vector<int> parts = pugs::io::NearestTriangleParts(mesh, centres);
  std::size_t labelled = 0, correct = 0;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    if (cloud[i].material == pugs::kNoMaterial) continue;
    ++labelled;
    const auto it = candidate_of_part.find(parts[i]);
    correct += it != candidate_of_part.end() && cloud[i].material == static_cast<std::uint32_t>(it->second);
  }
  std::printf("| %s | %s | %.2f%% | %zu labelled |\n", sample.filename().c_str(), propagated.c_str(),
              labelled ? 100.0 * correct / labelled : 0.0, labelled);
  return 0;
}

int main(int argc, char** argv) {
  std::vector<double> label_noise;
  for (int i = 1; i + 1 < argc; ++i)
    if (std::string(argv[i]) == "--label-noise") {
      std::stringstream list(argv[i + 1]);
      for (std::string f; std::getline(list, f, ',');) {
        char* end = nullptr;
        const double v = std::strtod(f.c_str(), &end);
        if (f.empty() || *end != '\0' || !(v >= 0.0 && v <= 1.0)) {
          std::cerr << "filters_measure: --label-noise wants fractions in [0, 1] separated by commas, not '"
                    << argv[i + 1] << "'\n";
          return 2;
        }
        label_noise.push_back(v);
      }
      for (int j = i; j + 2 < argc; ++j) argv[j] = argv[j + 2];
      argc -= 2;
      break;
    }
  if (argc == 5 && std::string(argv[1]) == "--accuracy") {
    try {
      return Accuracy(argv[2], argv[3], argv[4]);
    } catch (const std::exception& e) {
      std::cerr << "error: " << e.what() << "\n";
      return 1;
    }
  }
  if (argc < 3) {
    std::cerr << "usage: filters_measure SAMPLE_DIR GAUSSIANS [FEATURE_GAUSSIANS] [OUT.json]\n"
                 "       filters_measure --accuracy SAMPLE_DIR PROPAGATED_GAUSSIANS MATERIALS_JSON\n";
    return 2;
  }
  try {
    const fs::path sample = argv[1];
    const std::string features_path = argc > 3 ? argv[3] : "";
    const fs::path out_path = argc > 4 ? argv[4] : "";
    const json truth = json::parse(pugs::ReadTextFile(sample / "ground_truth.json"));
    const json reference = json::parse(pugs::ReadTextFile(sample / "reference_answer.json"));
    const double depth_scale = truth.at("depth_scale_m").get<double>();
    std::vector<pugs::vlm::Material> candidates;
    std::map<std::string, int> candidate_of_name;
    for (const auto& m : reference.at("materials")) {
      pugs::vlm::Material material;
      material.name = m.at("name").get<std::string>();
      material.density_kg_m3 = {m.at("density_kg_m3")[0].get<double>(), m.at("density_kg_m3")[1].get<double>()};
      candidate_of_name[material.name] = static_cast<int>(candidates.size());
      candidates.push_back(material);
    }
    std::map<int, int> candidate_of_part;
    for (const auto& part : truth.at("parts"))
      candidate_of_part[part.at("part_id").get<int>()] = candidate_of_name.at(part.at("material").get<std::string>());

    const pugs::GaussianCloud::Ptr cloud(new pugs::GaussianCloud(
        pugs::io::LoadGaussians(features_path.empty() ? std::string(argv[2]) : features_path)));
    const pugs::io::Scene scene = pugs::io::LoadScene(sample);
    pf::SourceSampler<pugs::GaussianPoint> sampler;
    sampler.setInputCloud(cloud);
    const pugs::GaussianCloud::Ptr sources(new pugs::GaussianCloud);
    sampler.filter(*sources);
    const double tolerance = 0.02 * sampler.getBounds().Diagonal();
    std::fprintf(stderr, "%s: %zu Gaussians, %zu sources, tolerance %.4g m, %zu views\n", sample.c_str(), cloud->size(),
                 sources->size(), tolerance, scene.views.size());

    // Ground-truth visibility and the part label per (source, view).
    const std::size_t n = sources->size(), v_count = scene.views.size();
    std::vector<std::vector<char>> truth_visible(v_count, std::vector<char>(n, 0));
    std::vector<std::vector<int>> part_at(v_count, std::vector<int>(n, 0));
    std::vector<std::vector<float>> truth_depth(v_count, std::vector<float>(n, -1.f));  // -1: outside
    std::vector<std::vector<int>> pixel_of(v_count, std::vector<int>(n, -1));
    std::vector<cv::Mat> masks(v_count);
    for (std::size_t v = 0; v < v_count; ++v) {
      const auto& view = scene.views[v];
      const cv::Mat depth = cv::imread((sample / "gt/depth" / view.name).string(), cv::IMREAD_UNCHANGED);
      const cv::Mat part = cv::imread((sample / "gt/part" / view.name).string(), cv::IMREAD_UNCHANGED);
      if (depth.empty() || part.empty()) throw pugs::DataError(sample / "gt", "missing depth or part for " + view.name);
      masks[v] = pugs::io::LoadViewImage(view).alpha;
      for (std::size_t i = 0; i < n; ++i) {
        const auto& p = (*sources)[i];
        const Eigen::Vector3d c = view.cam_from_world * Eigen::Vector3d(p.x, p.y, p.z);
        if (c.z() <= 0) continue;
        const double u = view.camera.fx() * c.x() / c.z() + view.camera.cx();
        const double w = view.camera.fy() * c.y() / c.z() + view.camera.cy();
        const int x = static_cast<int>(std::floor(u)), y = static_cast<int>(std::floor(w));
        if (x < 0 || y < 0 || x >= depth.cols || y >= depth.rows) continue;
        const double d = depth.at<std::uint16_t>(y, x) * depth_scale;
        truth_visible[v][i] = d > 0 && c.z() <= d + tolerance;
        truth_depth[v][i] = static_cast<float>(d);
        pixel_of[v][i] = y * depth.cols + x;
        part_at[v][i] = part.at<std::uint8_t>(y, x);
      }
    }

    json report;
    report["sample"] = sample.filename().string();
    report["gaussians"] = cloud->size();
    report["sources"] = n;
    report["tolerance_m"] = tolerance;
    std::size_t truth_pairs = 0;
    for (const auto& row : truth_visible)
      for (const char t : row) truth_pairs += t;
    report["truth_visible_pairs"] = truth_pairs;
    report["pairs"] = n * v_count;
    const std::vector<Mode> modes = {
        {"rendered-depth expected a>=0.5", pf::OcclusionTest::kRenderedDepth, pf::DepthEstimator::kExpected,
         0.5},
        {"rendered-depth plane a>=0.5", pf::OcclusionTest::kRenderedDepth, pf::DepthEstimator::kPlane, 0.5},
        {"rendered-depth median", pf::OcclusionTest::kRenderedDepth, pf::DepthEstimator::kMedian, 0.5},
        {"rendered-depth median + 1 ray sigma", pf::OcclusionTest::kRenderedDepth,
         pf::DepthEstimator::kMedian, 0.5, 0.0, 1.0},
        {"rendered-depth median, opacity>=0.5", pf::OcclusionTest::kRenderedDepth,
         pf::DepthEstimator::kMedian, 0.5, 0.5, 0.0},
        {"rendered-depth expected a>=0.5 + 1 ray sigma", pf::OcclusionTest::kRenderedDepth,
         pf::DepthEstimator::kExpected, 0.5, 0.0, 1.0},
        {"rendered-depth plane a>=0.5 + 1 ray sigma", pf::OcclusionTest::kRenderedDepth,
         pf::DepthEstimator::kPlane, 0.5, 0.0, 1.0},
        {"rendered-depth expected a>=0.5, opacity>=0.5", pf::OcclusionTest::kRenderedDepth,
         pf::DepthEstimator::kExpected, 0.5, 0.5, 0.0},
        {"zbuffer (reference)", pf::OcclusionTest::kZBuffer, pf::DepthEstimator::kExpected, 0.5}};
    std::vector<std::vector<std::uint32_t>> views_of_point(n);
    for (const Mode& mode : modes) {
      std::size_t agree = 0, tp = 0, fp = 0, fn = 0;
      // Diagnostics: why the filter and the truth disagree.
      std::vector<std::size_t> hist_z(11, 0), hist_r(11, 0);
      // Pairs whose truth is clear: the source lies more than one tolerance from the decision
      // boundary (GT depth + tolerance), or projects outside the object.
      std::size_t clear = 0, clear_agree = 0;
      std::size_t fp_no_surface = 0, fp_truth_background = 0, fp_depth = 0, fn_mask = 0, fn_depth = 0;
      for (std::size_t v = 0; v < v_count; ++v) {
        const auto& view = scene.views[v];
        pf::VisibilityFilter<pugs::GaussianPoint> filter;
        filter.setInputCloud(sources);
        filter.setCamera(view.camera, view.cam_from_world);
        filter.setMask(masks[v]);
        filter.setOcclusionTest(mode.test);
        filter.setTolerance(tolerance);
        if (mode.ray_sigmas > 0) {
          std::vector<float> extra(n);
          for (std::size_t i = 0; i < n; ++i)
            extra[i] = static_cast<float>(mode.ray_sigmas * pf::RayStdDev((*sources)[i], view.cam_from_world));
          filter.setPointTolerances(extra);
        }
        pf::DepthMap rendered;
        if (mode.test == pf::OcclusionTest::kRenderedDepth) {
          pf::DepthRenderOptions options;
          options.estimator = mode.estimator;
          options.min_alpha = mode.min_alpha;
          options.min_opacity = mode.min_opacity;
          rendered = pf::RenderDepth(*cloud, view.camera, view.cam_from_world, options);
          filter.setDepthMap(rendered);
        }
        pcl::Indices seen;
        filter.filter(seen);
        std::vector<char> ours(n, 0);
        for (const auto i : seen) ours[i] = 1;
        for (std::size_t i = 0; i < n; ++i) {
          const bool o = ours[i], t = truth_visible[v][i];
          agree += o == t;
          {
            bool is_clear = truth_depth[v][i] <= 0;
            if (!is_clear) {
              const auto& p = (*sources)[i];
              const double z = (view.cam_from_world * Eigen::Vector3d(p.x, p.y, p.z)).z();
              is_clear = std::abs(z - truth_depth[v][i] - tolerance) > tolerance;
            }
            clear += is_clear;
            clear_agree += is_clear && o == t;
          }
          tp += o && t;
          fp += o && !t;
          fn += !o && t;
          if (&mode == &modes.front() && !rendered.depth.empty() && pixel_of[v][i] >= 0 && truth_depth[v][i] > 0) {
            const auto& p = (*sources)[i];
            const double z = (view.cam_from_world * Eigen::Vector3d(p.x, p.y, p.z)).z();
            const double a = (z - truth_depth[v][i]) / tolerance;
            const float r = rendered.depth[pixel_of[v][i]];
            const double b = std::isnan(r) ? 99 : (r - truth_depth[v][i]) / tolerance;
            hist_z[std::clamp(static_cast<int>(std::floor(a)) + 5, 0, 10)]++;
            hist_r[std::clamp(static_cast<int>(std::floor(b)) + 5, 0, 10)]++;
          }
          if (o != t && !rendered.depth.empty() && pixel_of[v][i] >= 0) {
            const float r = rendered.depth[pixel_of[v][i]];
            const float m = masks[v].at<float>(pixel_of[v][i] / masks[v].cols, pixel_of[v][i] % masks[v].cols);
            if (o) {
              if (truth_depth[v][i] == 0) ++fp_truth_background;
              else if (std::isnan(r)) ++fp_no_surface;
              else ++fp_depth;
            } else {
              if (m < 0.5f) ++fn_mask;
              else ++fn_depth;
            }
          }
        }
        if (&mode == &modes.front())
          for (const auto i : seen) views_of_point[i].push_back(static_cast<std::uint32_t>(v));
      }
      const double pairs = static_cast<double>(n * v_count);
      if (&mode == &modes.front()) {
        std::fprintf(stderr, "  (z - gt depth)/tol bins [<-4 .. >=5]:");
        for (auto h : hist_z) std::fprintf(stderr, " %zu", h);
        std::fprintf(stderr, "\n  (rendered - gt depth)/tol at the source pixel:");
        for (auto h : hist_r) std::fprintf(stderr, " %zu", h);
        std::fprintf(stderr, "\n");
      }
      if (mode.test == pf::OcclusionTest::kRenderedDepth)
        std::fprintf(stderr, "  %s: false visible: %zu truth background, %zu no rendered surface, %zu depth; "
                     "false occluded: %zu outside mask, %zu depth\n", mode.name.c_str(), fp_truth_background,
                     fp_no_surface, fp_depth, fn_mask, fn_depth);
      report["visibility"][mode.name] = {{"agreement", agree / pairs},
                                         {"clear_pairs", clear},
                                         {"agreement_clear", clear ? double(clear_agree) / clear : 0.0},
                                         {"precision", tp + fp ? double(tp) / (tp + fp) : 0.0},
                                         {"recall", tp + fn ? double(tp) / (tp + fn) : 0.0},
                                         {"visible_pairs", tp + fp}};
      std::printf("| %s | %s | %.2f%% | %.2f%% of %.1f%% | %.3f | %.3f |\n", sample.filename().c_str(), mode.name.c_str(),
                  100.0 * agree / pairs, clear ? 100.0 * clear_agree / clear : 0.0, 100.0 * clear / pairs, tp + fp ? double(tp) / (tp + fp) : 0.0, tp + fn ? double(tp) / (tp + fn) : 0.0);
    }

    // Part-label sources (our harness), from the rendered-depth (default) visibility.
    const int k = static_cast<int>(candidates.size());
    const pugs::GaussianCloud::Ptr labelled(new pugs::GaussianCloud(*sources));
    std::size_t unlabelled = 0;
    for (std::size_t i = 0; i < n; ++i) {
      auto& s = (*labelled)[i];
      for (float& p : s.mat_prob) p = 0.f;
      double votes = 0;
      for (const auto v : views_of_point[i]) {
        const int part = part_at[v][i];
        if (part == 0 || !candidate_of_part.count(part)) continue;
        s.mat_prob[candidate_of_part[part]] += 1.f;
        votes += 1;
      }
      if (votes == 0) ++unlabelled;
      for (int c = 0; c < k; ++c) s.mat_prob[c] = votes ? static_cast<float>(s.mat_prob[c] / votes) : 0.f;
    }
    report["sources_without_label"] = unlabelled;
    if (!out_path.empty()) {
      // The harness's labelled sources and candidates, for running pugs_propagate on them.
      pugs::io::SaveGaussianPcd(fs::path(out_path).replace_extension(".sources.pcd"), *labelled);
      pugs::vlm::MaterialsDocument document;
      document.answer.materials = candidates;
      document.provenance.source = "response-file";
      document.provenance.response_provenance = "filters_measure: reference_answer.json candidates";
      pugs::WriteTextAtomically(fs::path(out_path).replace_extension(".materials.json"),
                                pugs::vlm::MaterialsDocumentToJson(document));
    }

    // Truth per target Gaussian: nearest mesh triangle's part.
    const pugs::io::TriangleMesh mesh = pugs::io::LoadTriangleMesh(sample / "mesh.ply");
    std::vector<Eigen::Vector3d, Eigen::aligned_allocator<Eigen::Vector3d>> centres;
    for (const auto& p : *cloud) centres.emplace_back(p.x, p.y, p.z);
    const std::vector<int> parts = pugs::io::NearestTriangleParts(mesh, centres);

    bool has_features = false;
    for (const auto& p : *cloud)
      for (const float f : p.feat) has_features |= f != 0.f;
    struct Run {
      pf::PropagationMethod method;
      double temperature;
      std::string name;
      int local_k = 16;
    };
    const std::vector<Run> runs = {{pf::PropagationMethod::kSoftmax, 0.1, "softmax"},
                                   {pf::PropagationMethod::kSoftmax, 0.05, "softmax T=0.05"},
                                   {pf::PropagationMethod::kSoftmax, 0.02, "softmax T=0.02"},
                                   {pf::PropagationMethod::kArgmax, 0.1, "argmax"},
                                   {pf::PropagationMethod::kKnn, 0.1, "knn"},
                                   {pf::PropagationMethod::kLocal, 0.1, "local k=4", 4},
                                   {pf::PropagationMethod::kLocal, 0.1, "local k=8", 8},
                                   {pf::PropagationMethod::kLocal, 0.1, "local k=16", 16},
                                   {pf::PropagationMethod::kLocal, 0.1, "local k=32", 32},
                                   {pf::PropagationMethod::kLocal, 0.1, "local k=64", 64}};
    std::vector<int> object_candidates;
    for (const auto& [part, c] : candidate_of_part)
      if (std::find(object_candidates.begin(), object_candidates.end(), c) == object_candidates.end())
        object_candidates.push_back(c);
    std::vector<std::pair<double, pugs::GaussianCloud::Ptr>> label_sets = {{0.0, labelled}};
    for (const double f : label_noise) {
      if (object_candidates.size() < 2) break;
      const pugs::GaussianCloud::Ptr noisy(new pugs::GaussianCloud(*labelled));
      std::mt19937 rng(1);
      std::uniform_real_distribution<double> unit(0.0, 1.0);
      for (auto& src : *noisy) {
        const auto top = std::max_element(src.mat_prob, src.mat_prob + k);
        if (*top <= 0.f || unit(rng) >= f) continue;
        std::vector<int> others;
        for (const int c : object_candidates)
          if (c != static_cast<int>(top - src.mat_prob)) others.push_back(c);
        const int wrong = others[std::uniform_int_distribution<std::size_t>(0, others.size() - 1)(rng)];
        for (int c = 0; c < k; ++c) src.mat_prob[c] = c == wrong ? 1.f : 0.f;
      }
      label_sets.emplace_back(f, noisy);
    }
    for (const auto& [noise, sources_used] : label_sets) {
      for (const Run& run_base : runs) {
        Run run = run_base;
        if (noise > 0) run.name += " noise=" + std::to_string(noise).substr(0, 4);
        const auto method = run.method;
        if (method != pf::PropagationMethod::kKnn && !has_features) continue;
        pf::MaterialPropagation propagation;
        propagation.setTemperature(run.temperature);
        propagation.setLocalNeighbours(run.local_k);
        propagation.setInputCloud(cloud);
        propagation.setSources(sources_used);
        propagation.setMaterials(candidates);
        propagation.setMethod(method);
        pugs::GaussianCloud result;
        propagation.filter(result);
        std::size_t correct = 0;
        std::vector<std::size_t> per_total(k, 0), per_correct(k, 0);
        for (const auto t : propagation.getTargetIndices()) {
          const int want = candidate_of_part.count(parts[t]) ? candidate_of_part[parts[t]] : -1;
          if (want >= 0) ++per_total[want];
          if (want >= 0 && result[t].material == static_cast<std::uint32_t>(want)) {
            ++correct;
            ++per_correct[want];
          }
        }
        const std::size_t targets = propagation.getTargetIndices().size();
        json per = json::object();
        for (int c = 0; c < k; ++c)
          per[candidates[c].name] = {
              {"targets", per_total[c]},
              {"accuracy", per_total[c] ? double(per_correct[c]) / per_total[c] : 0.0}};
        report["accuracy"][run.name] = {
            {"accuracy", double(correct) / targets},
            {"targets", targets},
            {"per_material", per},
            {"knn_fallback_targets", propagation.getStats().knn_fallback_targets}};
        std::printf("| %s | %s | %.2f%% | %zu targets |\n", sample.filename().c_str(), run.name.c_str(),
                    100.0 * correct / targets, targets);
      }
    }
    if (!out_path.empty()) pugs::WriteTextAtomically(out_path, report.dump(2) + "\n");
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "error: " << e.what() << "\n";
    return 1;
  }
}
