// pugs_segment: parts of a Gaussian cloud by clustering its region features (or, as a baseline,
// its centres); writes OUTDIR/segments.json (parts, counts, per-Gaussian labels, the adjusted
// Rand index against a mesh's parts when given) and OUTDIR/segments.ply (centres coloured by part).
#include <nlohmann/json.hpp>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>

#include "pugs/core/app.h"
#include "pugs/core/atomic_file.h"
#include "pugs/core/error.h"
#include "pugs/core/log.h"
#include "pugs/core/options.h"
#include "pugs/eval/adjusted_rand.h"
#include "pugs/io/gaussian_io.h"
#include "pugs/io/mesh.h"
#include "pugs/region/segmentation.h"

namespace {

// A qualitative palette (Tableau 10), then a golden-ratio hue walk for more parts.
std::array<std::uint8_t, 3> PartColour(int part) {
  static const std::uint8_t kTab10[10][3] = {{31, 119, 180}, {255, 127, 14}, {44, 160, 44},  {214, 39, 40},
                                             {148, 103, 189}, {140, 86, 75}, {227, 119, 194}, {127, 127, 127},
                                             {188, 189, 34},  {23, 190, 207}};
  if (part < 10) return {kTab10[part][0], kTab10[part][1], kTab10[part][2]};
  const double h = std::fmod(part * 0.618033988749895, 1.0) * 6;
  const double x = 1 - std::abs(std::fmod(h, 2.0) - 1);
  double r = 0, g = 0, b = 0;
  switch (static_cast<int>(h)) {
    case 0: r = 1, g = x; break;
    case 1: r = x, g = 1; break;
    case 2: g = 1, b = x; break;
    case 3: g = x, b = 1; break;
    case 4: r = x, b = 1; break;
    default: r = 1, b = x; break;
  }
  return {static_cast<std::uint8_t>(40 + 200 * r), static_cast<std::uint8_t>(40 + 200 * g),
          static_cast<std::uint8_t>(40 + 200 * b)};
}

void WriteSegmentsPly(const std::filesystem::path& path, const pugs::GaussianCloud& cloud, const std::vector<int>& labels) {
  pugs::WriteFileAtomically(path, [&](const std::filesystem::path& tmp) {
    std::ofstream f(tmp, std::ios::binary);
    f << "ply\nformat binary_little_endian 1.0\ncomment pugs_segment: Gaussian centres coloured by part\n"
      << "element vertex " << cloud.size()
      << "\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\nproperty uchar green\n"
         "property uchar blue\nproperty int part\nend_header\n";
    for (std::size_t i = 0; i < cloud.size(); ++i) {
      const float xyz[3] = {cloud[i].x, cloud[i].y, cloud[i].z};
      const auto c = PartColour(labels[i]);
      const std::int32_t part = labels[i];
      f.write(reinterpret_cast<const char*>(xyz), sizeof xyz);
      f.write(reinterpret_cast<const char*>(c.data()), 3);
      f.write(reinterpret_cast<const char*>(&part), sizeof part);
    }
    if (!f) throw pugs::DataError(path, "write failed");
  });
}

}  // namespace

int main(int argc, char** argv) {
  pugs::App app({"pugs_segment",
                 "Cluster Gaussians into parts by their region features (or positions) and score against a mesh.",
                 "pugs_segment GAUSSIANS OUTDIR [--clusters K|auto] [--mesh mesh.ply] [--position-only] [options]",
                 "pugs_segment out/features/gaussians.pcd out/segments --mesh samples/scenes/pugs_stool_0002/mesh.ply"});
  std::string input, outdir, clusters = "auto", mesh_path;
  pugs::region::SegmentOptions options;
  double opaque_threshold = 0.95;
  auto& cli = app.cli();
  cli.add_option("gaussians", input, "Gaussian cloud with region features (pugs_region_features)")->required();
  cli.add_option("outdir", outdir, "Output folder (segments.json, segments.ply)")->required();
  cli.add_option("--clusters", clusters, "Number of parts, or auto (best silhouette in --min-clusters..--max-clusters)")
      ->capture_default_str();
  cli.add_option("--min-clusters", options.min_clusters, "Smallest number of parts tried by auto")->capture_default_str();
  cli.add_option("--max-clusters", options.max_clusters, "Largest number of parts tried by auto")->capture_default_str();
  cli.add_flag("--position-only", options.position_only, "Cluster the centres instead of the features (baseline)");
  cli.add_option(
         "--position-weight", options.position_weight,
         "Features are clustered with the centres, scaled to this robust diagonal (0 = features alone)")
      ->capture_default_str();
  cli.add_option("--fit-min-opacity", options.fit_min_opacity,
                 "Fit the clusters on Gaussians at least this opaque; all are then labelled")
      ->capture_default_str();
  cli.add_option("--vote", options.vote_neighbours, "Majority vote of the part over this many nearest centres (0 = off)")
      ->capture_default_str();
  cli.add_option("--merge-chromaticity", options.merge_chromaticity,
                 "Merge parts whose mean chromaticities (linear rgb / sum per Gaussian) differ by less than "
                 "this: one colour split by shading -> one part (0 = off)")
      ->capture_default_str();
  cli.add_option("--merge-min-saturation", options.merge_min_saturation,
                 "Parts less saturated than this (greys, blacks) are never merged by chromaticity")
      ->capture_default_str();
  cli.add_option("--merge-colour", options.merge_colour,
                 "Merge parts whose mean colours differ by less than this CIELAB Delta E (0 = off): regions -> material parts")
      ->capture_default_str();
  cli.add_option("--silhouette-samples", options.silhouette_samples, "Gaussians the silhouette is computed on")
      ->capture_default_str();
  cli.add_option("--seed", options.seed, "Random seed (k-means++ seeding, silhouette sample)")->capture_default_str();
  cli.add_option("--mesh", mesh_path, "Mesh with per-face part_id: adjusted Rand index against its nearest-face parts");
  cli.add_option("--opaque-threshold", opaque_threshold, "The ARI is also given over Gaussians above this opacity")
      ->capture_default_str();

  return app.Run(argc, argv, [&] {
    if (clusters == "auto") {
      options.clusters = 0;
    } else {
      try {
        std::size_t used = 0;
        options.clusters = std::stoi(clusters, &used);
        if (used != clusters.size() || options.clusters < 1) throw std::invalid_argument(clusters);
      } catch (const std::exception&) {
        throw pugs::OptionError("--clusters must be a positive integer or auto, not '" + clusters + "'");
      }
    }
    pugs::CheckOptions(options);
    const std::filesystem::path out(outdir);
    if (std::filesystem::exists(out) && !std::filesystem::is_directory(out))
      throw pugs::OptionError("OUTDIR exists and is not a folder: " + outdir);

    pugs::TicToc timer;
    pugs::LogHighlight("Loading " + input + " ");
    const pugs::GaussianCloud cloud = pugs::io::LoadGaussians(input);
    timer.LogDone(cloud.size(), "Gaussians");
    std::optional<pugs::io::TriangleMesh> mesh;
    if (!mesh_path.empty()) {
      mesh = pugs::io::LoadTriangleMesh(mesh_path);
      if (mesh->triangles.empty()) throw pugs::DataError(mesh_path, "the mesh has no triangles");
    }

    timer.Tic();
    pugs::LogHighlight(std::string("Clustering by ") + (options.position_only ? "position " : "feature "));
    pugs::region::Segmentation seg;
    try {
      seg = pugs::region::SegmentGaussians(cloud, options);
    } catch (const pugs::DataError& e) {
      if (!e.file().empty()) throw;
      throw pugs::DataError(input, e.what());  // the cloud is the problem: name it
    }
    timer.LogDone(seg.clusters, "parts");
    for (const auto& [k, s] : seg.silhouette) pugs::LogVerbose("  k " + std::to_string(k) + ": silhouette " + std::to_string(s));

    nlohmann::json doc = {{"format", "pugs.segments/1"},
                          {"tool", "pugs_segment " + pugs::VersionString()},
                          {"input", input},
                          {"space", options.position_only ? "position" : "feature"},
                          {"options",
                           {{"clusters", clusters},
                            {"min_clusters", options.min_clusters},
                            {"max_clusters", options.max_clusters},
                            {"position_weight", options.position_weight},
                            {"fit_min_opacity", options.fit_min_opacity},
                            {"vote", options.vote_neighbours},
                            {"merge_chromaticity", options.merge_chromaticity},
                            {"merge_min_saturation", options.merge_min_saturation},
                            {"merge_colour", options.merge_colour},
                            {"silhouette_samples", options.silhouette_samples},
                            {"seed", options.seed}}},
                          {"num_gaussians", cloud.size()},
                          {"fitted_gaussians", seg.fitted},
                          {"regions", seg.regions},
                          {"clusters", seg.clusters},
                          {"counts", seg.counts}};
    nlohmann::json sil = nlohmann::json::array();
    for (const auto& [k, s] : seg.silhouette) sil.push_back({{"k", k}, {"silhouette", s}});
    doc["silhouette"] = sil;
    if (mesh) {
      timer.Tic();
      pugs::LogHighlight("Ground-truth parts from " + mesh_path + " ");
      std::vector<Eigen::Vector3d, Eigen::aligned_allocator<Eigen::Vector3d>> centres;
      for (const auto& p : cloud) centres.emplace_back(p.x, p.y, p.z);
      const std::vector<int> truth = pugs::io::NearestTriangleParts(*mesh, centres);
      std::vector<int> t_opaque, l_opaque;
      for (std::size_t i = 0; i < cloud.size(); ++i)
        if (pugs::ActivatedOpacity(cloud[i]) > opaque_threshold) t_opaque.push_back(truth[i]), l_opaque.push_back(seg.labels[i]);
      const double ari = pugs::eval::AdjustedRandIndex(truth, seg.labels);
      const double ari_opaque = t_opaque.empty() ? 0.0 : pugs::eval::AdjustedRandIndex(t_opaque, l_opaque);
      timer.LogDone(cloud.size(), "Gaussians labelled");
      pugs::LogInfo("  adjusted Rand index " + std::to_string(ari) + " (opacity > " + std::to_string(opaque_threshold) +
                    ": " + std::to_string(ari_opaque) + ", " + std::to_string(t_opaque.size()) + " Gaussians)");
      std::map<int, std::map<int, int>> table;
      for (std::size_t i = 0; i < cloud.size(); ++i) ++table[seg.labels[i]][truth[i]];
      nlohmann::json contingency = nlohmann::json::array();
      for (const auto& [cluster, row] : table)
        for (const auto& [part, count] : row) contingency.push_back({{"cluster", cluster}, {"part_id", part}, {"count", count}});
      std::map<int, int> part_counts;
      for (int p : truth) ++part_counts[p];
      nlohmann::json parts = nlohmann::json::array();
      for (const auto& [p, c] : part_counts) parts.push_back({{"part_id", p}, {"count", c}});
      doc["ground_truth"] = {{"mesh", mesh_path},
                             {"parts", parts},
                             {"ari", ari},
                             {"ari_opaque", ari_opaque},
                             {"opaque_threshold", opaque_threshold},
                             {"opaque_gaussians", t_opaque.size()},
                             {"contingency", contingency}};
    }
    doc["labels"] = seg.labels;

    timer.Tic();
    pugs::LogHighlight("Saving to " + outdir + " ");
    pugs::WriteFolderAtomically(  // as a whole: never labels of one run beside another's
        out,
        [&](const std::filesystem::path& staging) {
          WriteSegmentsPly(staging / "segments.ply", cloud, seg.labels);
          pugs::WriteTextAtomically(staging / "segments.json", doc.dump() + "\n");
        },
        [](const std::string& name) { return name == "segments.ply" || name == "segments.json"; });
    timer.LogDone(2, "files");
  });
}
