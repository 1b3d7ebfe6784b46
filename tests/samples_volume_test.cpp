// The shipped samples' stated volumes equal CGAL's closed-mesh volumes of mesh.ply to 1e-6
// (kept apart from samples_test.cpp: CGAL templates are slow to compile).
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/measure.h>
#include <CGAL/Polygon_mesh_processing/orientation.h>
#include <CGAL/Surface_mesh.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <map>

#include "pugs/core/atomic_file.h"
#include "pugs/io/mesh.h"
#include "pugs/io/scene.h"

namespace {

const std::filesystem::path kSamples = std::filesystem::path(PUGS_SOURCE_DIR) / "samples";

std::vector<std::string> SampleIds() {
  return pugs::io::LoadDataset(kSamples).scene_ids;
}

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using SurfaceMesh = CGAL::Surface_mesh<Kernel::Point_3>;

class SampleVolumes : public ::testing::TestWithParam<std::string> {};

TEST_P(SampleVolumes, PartVolumesEqualCgalClosedMeshVolumes) {
  const std::filesystem::path folder = kSamples / "scenes" / GetParam();
  const auto truth = nlohmann::json::parse(pugs::ReadTextFile(folder / "ground_truth.json"));
  const pugs::io::TriangleMesh mesh = pugs::io::LoadTriangleMesh(folder / truth.at("mesh").get<std::string>());
  double pure_volume = 0, total_mass = 0;
  for (const auto& part : truth.at("parts")) {
    const int id = part.at("part_id").get<int>();
    // Independent computation: a CGAL surface mesh of this part's triangles.
    SurfaceMesh surface;
    std::map<int, SurfaceMesh::Vertex_index> vertex_of;
    for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
      if (mesh.triangle_parts[t] != id) continue;
      SurfaceMesh::Vertex_index corners[3];
      for (int k = 0; k < 3; ++k) {
        const int index = mesh.triangles[t][k];
        auto it = vertex_of.find(index);
        if (it == vertex_of.end()) {
          const auto& p = mesh.vertices[index];
          it = vertex_of.emplace(index, surface.add_vertex(Kernel::Point_3(p.x(), p.y(), p.z()))).first;
        }
        corners[k] = it->second;
      }
      ASSERT_NE(surface.add_face(corners[0], corners[1], corners[2]), SurfaceMesh::null_face())
          << "part " << id << ": non-manifold triangle " << t;
    }
    ASSERT_TRUE(CGAL::is_closed(surface)) << "part " << id << " is not closed";
    ASSERT_TRUE(CGAL::Polygon_mesh_processing::is_outward_oriented(surface)) << "part " << id;
    const double cgal_volume = CGAL::Polygon_mesh_processing::volume(surface);
    const double stated = part.at("volume_m3").get<double>();
    EXPECT_NEAR(cgal_volume, stated, 1e-6 * stated) << "part " << id;
    EXPECT_NEAR(pugs::io::SignedVolume(mesh, id), stated, 1e-6 * stated) << "part " << id;
    EXPECT_NEAR(part.at("mass_kg").get<double>(), stated * part.at("density_kg_m3").get<double>(), 1e-9);
    pure_volume += stated;
    total_mass += part.at("mass_kg").get<double>();
  }
  EXPECT_NEAR(truth.at("pure_volume_m3").get<double>(), pure_volume, 1e-12);
  EXPECT_NEAR(truth.at("total_mass_kg").get<double>(), total_mass, 1e-9);
  EXPECT_GE(truth.at("enclosed_volume_m3").get<double>(), pure_volume * (1 - 1e-9));
  const pugs::io::Dataset dataset = pugs::io::LoadDataset(kSamples);
  EXPECT_NEAR(dataset.MassKg(GetParam()).value(), total_mass, 1e-9);
}

INSTANTIATE_TEST_SUITE_P(Shipped, SampleVolumes, ::testing::ValuesIn(SampleIds()));

}  // namespace
