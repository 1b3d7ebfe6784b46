// Measurement on the shipped samples with Gaussians sampled on the ground-truth mesh
// (scripts/mesh_to_gaussians.py, into a temporary folder): enclosed volume vs the ground
// truth's enclosed volume, shell volumes vs the pure volume, and the paper's mass with the
// hand-written reference answers (materials assigned by the part colour the script uses).
// The numbers are reported in docs/volume.md.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cstdio>
#include <cstdlib>
#include <numbers>
#include <unordered_set>

#include <sys/wait.h>

#include "pugs/core/atomic_file.h"
#include "pugs/io/gaussian_io.h"
#include "pugs/io/mesh.h"
#include "pugs/volume/occupancy.h"
#include "pugs/volume/volume_report.h"

namespace pugs::volume {
namespace {

const std::filesystem::path kSource(PUGS_SOURCE_DIR);

// scripts/mesh_to_gaussians.py PALETTE, indexed by part_id % 8.
const float kPalette[8][3] = {{0.85f, 0.85f, 0.82f}, {0.55f, 0.35f, 0.2f}, {0.6f, 0.6f, 0.65f}, {0.2f, 0.3f, 0.7f},
                              {0.8f, 0.3f, 0.2f},    {0.3f, 0.6f, 0.3f},   {0.9f, 0.8f, 0.3f},  {0.5f, 0.2f, 0.6f}};

int PartOf(const GaussianPoint& p) {
  const Eigen::Vector3f rgb = DcColour(p);
  int best = 0;
  float best_d = 1e9f;
  for (int i = 0; i < 8; ++i) {
    const float d = (rgb - Eigen::Vector3f(kPalette[i][0], kPalette[i][1], kPalette[i][2])).squaredNorm();
    if (d < best_d) best_d = d, best = i;
  }
  return best;
}

struct Row {
  std::string id;
  double gt_pure, gt_enclosed, gt_mass;
  double enclosed, closed, occupied, hull, paper_mass_mid, paper_low, paper_high;
};

Row Measure(const std::string& id, int count) {
  const auto scene = kSource / "samples/scenes" / id;
  const auto dir = std::filesystem::temp_directory_path() / ("pugs_volume_samples_" + id);
  std::filesystem::create_directories(dir);
  const auto ply = dir / "gaussians.ply";
  const std::string command = "python3 " + (kSource / "scripts/mesh_to_gaussians.py").string() + " " +
                              (scene / "mesh.ply").string() + " " + ply.string() + " --count " +
                              std::to_string(count) + " > /dev/null";
  EXPECT_EQ(std::system(command.c_str()), 0) << command;
  GaussianCloud cloud = io::LoadGaussians(ply);
  const auto gt = nlohmann::json::parse(ReadTextFile(scene / "ground_truth.json"));
  // One material per part, in the order of ground_truth.json's parts (the reference answers
  // list them in that order).
  std::vector<int> part_ids;
  for (const auto& part : gt["parts"]) part_ids.push_back(part["part_id"].get<int>() % 8);
  for (auto& p : cloud) {
    const int part = PartOf(p);
    for (std::size_t k = 0; k < part_ids.size(); ++k)
      if (part_ids[k] == part) p.mat_prob[k] = 1.0f;
  }
  VolumeReport report;
  report.materials = LoadMaterialCandidates(scene / "reference_answer.json");
  report.integral = IntegrateGaussians(cloud, {}, &*report.materials, ply);
  const GaussianCloud opaque = OpaqueGaussians(cloud, 0.95);
  report.occupancy_options.convergence_levels = 4;
  // Half the automatic voxel size (PUGS_VOLUME_VOXEL_SCALE overrides the factor).
  const double scale = std::getenv("PUGS_VOLUME_VOXEL_SCALE") ? std::atof(std::getenv("PUGS_VOLUME_VOXEL_SCALE")) : 0.5;
  report.occupancy_options.voxel_size = scale * AutoVoxelSize(OpaqueGaussians(cloud, 0.95), 2.0);
  report.occupancy = ComputeOccupancy(opaque, report.occupancy_options, dir / "occupancy.vdb");
  report.convex_hull = ConvexHullVolume(opaque);
  WriteTextAtomically(dir / "volume.json", VolumeReportToJson(report));
  const auto& fine = report.occupancy->levels.back();
  const Interval paper = report.integral.MassForVolume(*report.materials->pure_volume_m3);
  std::printf("%s: %zu Gaussians, voxel %.5f m (finest), closing %.5f m; written to %s\n", id.c_str(), cloud.size(),
              report.occupancy->voxel_size, report.occupancy->closing_distance, dir.c_str());
  for (const auto& l : report.occupancy->levels)
    std::printf("  h %.5f occupied %.4g closed %.4g enclosed %.4g (gt enclosed %.4g, pure %.4g) small %zu %.2fs\n",
                l.voxel_size, l.occupied_volume_m3, l.closed_volume_m3, l.enclosed_volume_m3,
                gt["enclosed_volume_m3"].get<double>(), gt["pure_volume_m3"].get<double>(), l.too_small_count,
                l.seconds);
  return {id,
          gt["pure_volume_m3"].get<double>(),
          gt["enclosed_volume_m3"].get<double>(),
          gt["total_mass_kg"].get<double>(),
          fine.enclosed_volume_m3,
          fine.closed_volume_m3,
          fine.occupied_volume_m3,
          report.convex_hull->volume_m3,
          paper.Mid(),
          paper.low,
          paper.high};
}

TEST(Samples, VolumesAndPaperMassOnMeshSampledGaussians) {
  const int count = std::getenv("PUGS_VOLUME_SAMPLE_COUNT") ? std::atoi(std::getenv("PUGS_VOLUME_SAMPLE_COUNT")) : 40000;
  std::printf("| sample | enclosed (gt) | enclosed | err | closed shell | occupied | pure (gt) | hull | "
              "paper mass [low, high] (gt) |\n");
  for (const std::string id : {"pugs_mug_0001", "pugs_stool_0002", "pugs_pan_0003"}) {
    const Row r = Measure(id, count);
    std::printf("| %s | %.4g | %.4g | %+.1f%% | %.4g (%+.1f%% of pure) | %.4g | %.4g | %.4g | %.3f [%.3f, %.3f] (%.3f, %+.1f%%) |\n",
                r.id.c_str(), r.gt_enclosed, r.enclosed, 100 * (r.enclosed / r.gt_enclosed - 1), r.closed,
                100 * (r.closed / r.gt_pure - 1), r.occupied, r.gt_pure, r.hull, r.paper_mass_mid, r.paper_low,
                r.paper_high, r.gt_mass, 100 * (r.paper_mass_mid / r.gt_mass - 1));
    EXPECT_GT(r.hull, r.enclosed * 0.99) << id;  // the hull bounds the enclosed volume
    // The flood fill enters open cavities (mug, pan), so the enclosed volume estimates the
    // solid; the stool's tube legs hold closed cavities (4 x pi 0.011^2 0.40 m = 6.1e-4 m^3,
    // scripts/blender/pugs_objects.py) that ground_truth.json does not list.
    const double closed_cavities = id == "pugs_stool_0002" ? 4 * std::numbers::pi * 0.011 * 0.011 * 0.40 : 0.0;
    EXPECT_LT(std::abs(r.enclosed / (r.gt_pure + closed_cavities) - 1), 0.30) << id;
    // One material: the Gaussian weights cancel and the paper's mass is the answer's pure
    // volume x its density midpoint (2300 against the true 2400 kg/m^3: -4.1%).
    if (id == "pugs_mug_0001") {
      EXPECT_NEAR(r.paper_mass_mid, 0.0001342 * 2300, 1e-6);
      EXPECT_GE(r.gt_mass, r.paper_low);
      EXPECT_LE(r.gt_mass, r.paper_high);
    }
  }
}

// Measurement on Gaussians reconstructed by pugs_reconstruct (PUGS_RECON_DIR/<id>/gaussians.pcd,
// not shipped; skipped without it), end to end through bin/pugs_volume with the scene (carving)
// and the hand-written reference answers. Probabilities, until the propagate stage is run:
// "gt-parts" = one-hot on the material of the ground-truth part of each Gaussian's nearest
// mesh triangle; "uniform" = equal over the candidates. The numbers are in docs/volume.md.
TEST(Samples, ReportOnReconstructedGaussians) {
  const char* recon = std::getenv("PUGS_RECON_DIR");
  if (!recon) GTEST_SKIP() << "set PUGS_RECON_DIR to a folder of <sample>/gaussians.pcd";
  const std::filesystem::path binary = std::filesystem::path(PUGS_BINARY_DIR) / "bin/pugs_volume";
  if (!std::filesystem::exists(binary)) GTEST_SKIP() << "pugs_volume not built";
  const char* extra = std::getenv("PUGS_VOLUME_ARGS");
  std::printf("| sample | probabilities | enclosed (gt) | enclosed | capped | err vs gt | pure (gt) | fill | carved | "
              "paper [low, high] | geometric | thickness | gt mass |\n");
  for (const std::string id : {"pugs_mug_0001", "pugs_stool_0002", "pugs_pan_0003"}) {
    const auto input = std::filesystem::path(recon) / id / "gaussians.pcd";
    if (!std::filesystem::exists(input)) continue;
    const auto scene = kSource / "samples/scenes" / id;
    const auto gt = nlohmann::json::parse(ReadTextFile(scene / "ground_truth.json"));
    const MaterialCandidates answer = LoadMaterialCandidates(scene / "reference_answer.json");
    GaussianCloud cloud = io::LoadGaussians(input);
    const io::TriangleMesh mesh = io::LoadTriangleMesh(scene / "mesh.ply");
    std::vector<Eigen::Vector3d, Eigen::aligned_allocator<Eigen::Vector3d>> centres;
    for (const auto& p : cloud) centres.emplace_back(p.x, p.y, p.z);
    const std::vector<int> parts = io::NearestTriangleParts(mesh, centres);
    for (const char* labels : {"gt-parts", "uniform"}) {
      for (std::size_t i = 0; i < cloud.size(); ++i) {
        std::fill(std::begin(cloud[i].mat_prob), std::end(cloud[i].mat_prob), 0.0f);
        for (std::size_t k = 0; k < answer.names.size(); ++k) {
          if (std::string(labels) == "uniform") {
            cloud[i].mat_prob[k] = 1.0f / answer.names.size();
            continue;
          }
          for (const auto& part : gt["parts"])
            if (part["part_id"].get<int>() == parts[i] && part["material"] == answer.names[k]) cloud[i].mat_prob[k] = 1.0f;
        }
      }
      const auto dir = std::filesystem::temp_directory_path() / ("pugs_volume_recon_" + id + "_" + labels);
      std::filesystem::create_directories(dir);
      io::SaveGaussianPcd(dir / "labelled.pcd", cloud);
      const std::string command = binary.string() + " " + (dir / "labelled.pcd").string() + " " + (dir / "out").string() +
                                  " --materials " + (scene / "reference_answer.json").string() + " --scene " +
                                  scene.string() + " --cap-up +z --id " + id + " " + (extra ? extra : "") + " -q";
      const int status = std::system(command.c_str());
      ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << command;
      const auto r = nlohmann::json::parse(ReadTextFile(dir / "out/report.json"));
      const auto& e = r["estimates"];
      const double gt_enclosed = gt["enclosed_volume_m3"].get<double>();
      const double capped = r["volumes"]["enclosed_capped"].get<double>();
      std::printf("| %s | %s | %.4g | %.4g | %.4g | %+.1f%% | %.4g | %.3f | %.4g | %.3f [%.3f, %.3f] | %.3f | %.3f | %.3f |\n",
                  id.c_str(), labels, gt_enclosed, r["volumes"]["enclosed"].get<double>(), capped,
                  100 * (capped / gt_enclosed - 1), gt["pure_volume_m3"].get<double>(), r["fill_factor"].get<double>(),
                  r["volumes"]["carved_visual_hull"].get<double>(), e["paper"]["mid_kg"].get<double>(),
                  e["paper"]["low_kg"].get<double>(), e["paper"]["high_kg"].get<double>(),
                  e["geometric"]["mid_kg"].get<double>(), e["thickness"]["mid_kg"].get<double>(),
                  gt["total_mass_kg"].get<double>());
      if (std::string(labels) == "gt-parts" && std::filesystem::exists(dir / "out/occupancy.vdb")) {
        // Issue 9 point 3: the paper's pure volume x a mean density weighted by the material
        // fractions of voxels instead of the opaque Gaussians' volumes. Each voxel (every
        // second per axis) is labelled by its nearest mesh triangle's part, i.e. what a
        // gt-parts Gaussian at that voxel carries (the ideal labelling). Measured, not shipped.
        for (const char* grid : {"enclosed", "enclosed_capped", "occupied"}) {
          const auto voxels = ReadVdbGridVoxelCentres(dir / "out/occupancy.vdb", grid, 2);
          const std::vector<Eigen::Vector3d, Eigen::aligned_allocator<Eigen::Vector3d>> points(voxels.begin(),
                                                                                             voxels.end());
          const std::vector<int> voxel_parts = io::NearestTriangleParts(mesh, points);
          std::vector<double> fraction(answer.names.size(), 0.0);
          for (const int part : voxel_parts)
            for (const auto& gt_part : gt["parts"])
              if (gt_part["part_id"].get<int>() == part)
                for (std::size_t k = 0; k < answer.names.size(); ++k)
                  if (gt_part["material"] == answer.names[k]) fraction[k] += 1.0 / voxel_parts.size();
          Interval mean;
          std::string fractions;
          for (std::size_t k = 0; k < answer.names.size(); ++k) {
            mean.low += fraction[k] * answer.density_kg_m3[k].low;
            mean.high += fraction[k] * answer.density_kg_m3[k].high;
            fractions += " " + answer.names[k] + " " + std::to_string(fraction[k]);
          }
          const Interval mass = mean.Scaled(*answer.pure_volume_m3);
          std::printf("    voxel weights (%s, %zu voxels):%s; mean density %.0f; paper volume x it: %.3f [%.3f, %.3f] "
                      "(gt %.3f, %+.1f%%)\n",
                      grid, voxels.size(), fractions.c_str(), mean.Mid(), mass.Mid(), mass.low, mass.high,
                      gt["total_mass_kg"].get<double>(), 100 * (mass.Mid() / gt["total_mass_kg"].get<double>() - 1));
        }
        // A plate model for the weights only: the boundary voxels of the grid (a face neighbour
        // outside), labelled as above, each material's share of them x its thickness midpoint
        // (the answer's thickness_m): f_k ~ A_k t_k, the solid volume of plates of that area.
        // The voxel-area factor (about 1.5 for oblique surfaces) is common and cancels.
        const auto vjson = nlohmann::json::parse(ReadTextFile(dir / "out/volume.json"));
        double h = 0.0;
        for (const auto& vol : vjson["volumes"])
          if (vol["name"] == "enclosed") h = vol["parameters"]["voxel_size_m"].get<double>();
        for (const char* grid : {"enclosed", "enclosed_capped"}) {
          if (!answer.HasAllThicknesses() || h <= 0.0) break;
          const auto voxels = ReadVdbGridVoxelCentres(dir / "out/occupancy.vdb", grid, 1);
          auto key = [](long x, long y, long z) { return (x + (1 << 20)) * (1LL << 42) + (y + (1 << 20)) * (1LL << 21) + (z + (1 << 20)); };
          std::unordered_set<long long> set;
          std::vector<Eigen::Vector3d, Eigen::aligned_allocator<Eigen::Vector3d>> boundary;
          for (const auto& c : voxels) set.insert(key(std::lround(c.x() / h), std::lround(c.y() / h), std::lround(c.z() / h)));
          for (const auto& c : voxels) {
            const long x = std::lround(c.x() / h), y = std::lround(c.y() / h), z = std::lround(c.z() / h);
            if (!set.count(key(x + 1, y, z)) || !set.count(key(x - 1, y, z)) || !set.count(key(x, y + 1, z)) ||
                !set.count(key(x, y - 1, z)) || !set.count(key(x, y, z + 1)) || !set.count(key(x, y, z - 1)))
              boundary.push_back(c);
          }
          const std::vector<int> boundary_parts = io::NearestTriangleParts(mesh, boundary);
          std::vector<double> weight(answer.names.size(), 0.0);
          for (const int part : boundary_parts)
            for (const auto& gt_part : gt["parts"])
              if (gt_part["part_id"].get<int>() == part)
                for (std::size_t k = 0; k < answer.names.size(); ++k)
                  if (gt_part["material"] == answer.names[k]) weight[k] += answer.thickness_m[k]->Mid();
          double total = 0.0;
          for (const double w : weight) total += w;
          Interval mean;
          std::string fractions;
          for (std::size_t k = 0; k < answer.names.size(); ++k) {
            mean.low += weight[k] / total * answer.density_kg_m3[k].low;
            mean.high += weight[k] / total * answer.density_kg_m3[k].high;
            fractions += " " + answer.names[k] + " " + std::to_string(weight[k] / total);
          }
          const Interval mass = mean.Scaled(*answer.pure_volume_m3);
          std::printf("    area x thickness weights (%s boundary, %zu voxels):%s; mean density %.0f; paper volume x it: "
                      "%.3f [%.3f, %.3f] (gt %.3f, %+.1f%%)\n",
                      grid, boundary.size(), fractions.c_str(), mean.Mid(), mass.Mid(), mass.low, mass.high,
                      gt["total_mass_kg"].get<double>(), 100 * (mass.Mid() / gt["total_mass_kg"].get<double>() - 1));
        }
        std::printf("    Gaussian-volume weights (paper):");
        const auto v = nlohmann::json::parse(ReadTextFile(dir / "out/volume.json"));
        for (const auto& [name, f] : v["density"]["material_volume_fraction"].items())
          std::printf(" %s %.4f", name.c_str(), f.get<double>());
        std::printf("\n");
      }
      std::printf("    written to %s; warnings:", (dir / "out").c_str());
      for (const auto& w : r["warnings"]) std::printf(" [%s]", w.get<std::string>().c_str());
      std::printf("\n");
    }
  }
}

}  // namespace
}  // namespace pugs::volume
