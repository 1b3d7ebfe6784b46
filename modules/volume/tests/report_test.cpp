#include "pugs/volume/volume_report.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "test_clouds.h"

namespace pugs::volume {
namespace {

TEST(VolumeReport, JsonHoldsEveryVolumeAndTheMasses) {
  GaussianCloud cloud = test::SolidSphere(0.05, 0.005);
  for (auto& p : cloud) p.mat_prob[0] = 1.0f;
  VolumeReport report;
  report.input = "sphere.pcd";
  MaterialCandidates materials;
  materials.names = {"wood"};
  materials.density_kg_m3 = {{600, 800}};
  materials.pure_volume_m3 = 0.0005;
  report.materials = materials;
  report.materials_path = "materials.json";
  report.integral = IntegrateGaussians(cloud, {}, &*report.materials);
  report.occupancy_options.convergence_levels = 2;
  report.occupancy = ComputeOccupancy(cloud, report.occupancy_options);
  report.convex_hull = ConvexHullVolume(cloud);
  const auto doc = nlohmann::json::parse(VolumeReportToJson(report));
  EXPECT_EQ(doc["format"], kVolumeFormat);
  EXPECT_EQ(doc["counts"]["opaque"], cloud.size());
  std::vector<std::string> names;
  for (const auto& v : doc["volumes"]) names.push_back(v["name"]);
  EXPECT_EQ(names, (std::vector<std::string>{"gaussian_sum", "occupied_shell", "closed_shell", "enclosed",
                                             "particle_level_set", "convex_hull", "pure_volume"}));
  EXPECT_EQ(doc["convergence"].size(), 2u);
  ASSERT_EQ(doc["mass"].size(), 4u);
  EXPECT_EQ(doc["mass"][0]["name"], "paper");
  EXPECT_NEAR(doc["mass"][0]["mass_kg"]["low"].get<double>(), 0.0005 * 600, 1e-9);
  EXPECT_NEAR(doc["mass"][0]["mass_kg"]["mid"].get<double>(), 0.0005 * 700, 1e-9);
  EXPECT_TRUE(doc.contains("fill_factor"));
  EXPECT_NEAR(doc["density"]["material_volume_fraction"]["wood"].get<double>(), 1.0, 1e-6);
}

TEST(VolumeReport, NoMassWithoutDensities) {
  const GaussianCloud cloud = test::SolidSphere(0.05, 0.005);
  VolumeReport report;
  report.integral = IntegrateGaussians(cloud, {});
  EXPECT_TRUE(MassEstimates(report).empty());
  const auto doc = nlohmann::json::parse(VolumeReportToJson(report));
  EXPECT_TRUE(doc["mass"].empty());
  EXPECT_EQ(doc["density"]["source"], "none");
}

}  // namespace
}  // namespace pugs::volume
