#include "pugs/volume/gaussian_integration.h"

#include <gtest/gtest.h>

#include <numbers>

#include "pugs/core/atomic_file.h"
#include "pugs/core/error.h"
#include "test_clouds.h"

namespace pugs::volume {
namespace {

GaussianPoint Ellipsoid(double a, double b, double c, double opacity) {
  GaussianPoint p;
  SetActivated(p, static_cast<float>(opacity), Eigen::Vector3f(a, b, c),
               Eigen::Quaternionf(Eigen::AngleAxisf(0.3f, Eigen::Vector3f(1, 2, 3).normalized())));
  return p;
}

TEST(GaussianIntegration, ClosedFormVolumeOfOpaqueGaussians) {
  GaussianCloud cloud;
  cloud.push_back(Ellipsoid(0.01, 0.02, 0.03, 0.99));
  cloud.push_back(Ellipsoid(0.02, 0.02, 0.02, 0.96));
  cloud.push_back(Ellipsoid(0.5, 0.5, 0.5, 0.9));  // below the 0.95 threshold: ignored
  const GaussianIntegral integral = IntegrateGaussians(cloud, {});
  const double f = std::pow(0.6826, 3) * 4.0 / 3.0 * std::numbers::pi;
  const double expected = f * (0.01 * 0.02 * 0.03 * 0.99 + 0.02 * 0.02 * 0.02 * 0.96);
  EXPECT_EQ(integral.total_count, 3u);
  EXPECT_EQ(integral.opaque_count, 2u);
  EXPECT_NEAR(integral.volume_sum_m3, expected, 1e-6 * expected);
  EXPECT_EQ(integral.density_source, DensitySource::kNone);
}

TEST(GaussianIntegration, FilledSphereWithinItsExpectedFactor) {
  // The integral counts only the +-1 sigma mass of each Gaussian, so for overlapping
  // Gaussians it is not the union volume; it is the sum of (4/3) pi s^3 0.6826^3 alpha.
  const GaussianCloud cloud = test::SolidSphere(0.1, 0.01);
  const GaussianIntegral integral = IntegrateGaussians(cloud, {});
  const double per = 4.0 / 3.0 * std::numbers::pi * 1e-6 * std::pow(0.6826, 3) * 0.99;
  EXPECT_NEAR(integral.volume_sum_m3, per * cloud.size(), 1e-4 * per * cloud.size());
}

TEST(GaussianIntegration, MassFromProbabilitiesAndRanges) {
  GaussianCloud cloud;
  cloud.push_back(Ellipsoid(0.01, 0.01, 0.01, 0.99));
  cloud.push_back(Ellipsoid(0.02, 0.01, 0.01, 0.99));
  cloud[0].mat_prob[0] = 1.0f;
  cloud[1].mat_prob[0] = 0.25f;
  cloud[1].mat_prob[1] = 0.75f;
  MaterialCandidates materials;
  materials.names = {"wood", "steel"};
  materials.density_kg_m3 = {{600, 800}, {7500, 8100}};
  materials.pure_volume_m3 = 0.002;
  const GaussianIntegral integral = IntegrateGaussians(cloud, {}, &materials);
  const double v0 = GaussianVolumeWeight(cloud[0]), v1 = GaussianVolumeWeight(cloud[1]);
  EXPECT_NEAR(v1 / v0, 2.0, 1e-5);
  const double low = (v0 * 600 + v1 * (0.25 * 600 + 0.75 * 7500)) / (v0 + v1);
  const double high = (v0 * 800 + v1 * (0.25 * 800 + 0.75 * 8100)) / (v0 + v1);
  EXPECT_NEAR(integral.mean_density_kg_m3.low, low, 1e-6 * low);
  EXPECT_NEAR(integral.mean_density_kg_m3.high, high, 1e-6 * high);
  const Interval paper = integral.MassForVolume(*materials.pure_volume_m3);
  EXPECT_NEAR(paper.low, 0.002 * low, 1e-9);
  EXPECT_NEAR(paper.Mid(), 0.002 * 0.5 * (low + high), 1e-9);
  EXPECT_NEAR(integral.material_volume_fraction[1], 0.75 * v1 / (v0 + v1), 1e-6);
}

TEST(GaussianIntegration, DensityFieldWithoutMaterials) {
  GaussianCloud cloud;
  cloud.push_back(Ellipsoid(0.01, 0.01, 0.01, 0.99));
  cloud[0].density[0] = 1000;
  cloud[0].density[1] = 1200;
  const GaussianIntegral integral = IntegrateGaussians(cloud, {});
  EXPECT_EQ(integral.density_source, DensitySource::kDensityField);
  EXPECT_NEAR(integral.mean_density_kg_m3.Mid(), 1100, 1e-3);
}

TEST(GaussianIntegration, RefusesWithoutOpaqueGaussians) {
  GaussianCloud cloud;
  cloud.push_back(Ellipsoid(0.01, 0.01, 0.01, 0.5));
  try {
    IntegrateGaussians(cloud, {}, nullptr, "scene/gaussians.pcd");
    FAIL() << "expected DataError";
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("scene/gaussians.pcd: no Gaussian has opacity above"), std::string::npos)
        << e.what();
  }
  EXPECT_THROW(IntegrateGaussians(GaussianCloud(), {}), DataError);
}

TEST(GaussianIntegration, RefusesMassWithoutProbabilities) {
  GaussianCloud cloud;
  cloud.push_back(Ellipsoid(0.01, 0.01, 0.01, 0.99));
  MaterialCandidates materials;
  materials.names = {"wood"};
  materials.density_kg_m3 = {{600, 800}};
  try {
    IntegrateGaussians(cloud, {}, &materials, "g.pcd");
    FAIL() << "expected DataError";
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("no material probabilities"), std::string::npos) << e.what();
  }
  cloud[0].mat_prob[3] = 1.0f;  // a slot beyond the single candidate
  EXPECT_THROW(IntegrateGaussians(cloud, {}, &materials), DataError);
}

TEST(GaussianIntegration, RejectsBadThreshold) {
  GaussianIntegrationOptions options;
  options.opacity_threshold = 1.0;
  EXPECT_FALSE(options.Check());
}

TEST(MaterialCandidates, ReadsTheReferenceAnswerFormat) {
  const auto m = LoadMaterialCandidates(std::filesystem::path(PUGS_SOURCE_DIR) /
                                        "samples/scenes/pugs_stool_0002/reference_answer.json");
  ASSERT_EQ(m.names.size(), 3u);
  EXPECT_EQ(m.names[1], "steel");
  EXPECT_DOUBLE_EQ(m.density_kg_m3[1].low, 7500);
  ASSERT_TRUE(m.pure_volume_m3.has_value());
  EXPECT_DOUBLE_EQ(*m.pure_volume_m3, 0.002768);
}

TEST(MaterialCandidates, RejectsMalformedFiles) {
  const auto dir = std::filesystem::temp_directory_path() / "pugs_volume_materials_test";
  std::filesystem::create_directories(dir);
  const auto bad = dir / "bad.json";
  WriteTextAtomically(bad, R"({"materials": [{"name": "wood", "density_kg_m3": [800, 600]}]})");
  EXPECT_THROW(LoadMaterialCandidates(bad), DataError);
  WriteTextAtomically(bad, R"({"materials": []})");
  EXPECT_THROW(LoadMaterialCandidates(bad), DataError);
  WriteTextAtomically(bad, "{ not json");
  EXPECT_THROW(LoadMaterialCandidates(bad), DataError);
  WriteTextAtomically(bad, R"({"materials": [{"name": "wood", "density_kg_m3": [600, 800]}], "pure_volume_m3": null})");
  EXPECT_FALSE(LoadMaterialCandidates(bad).pure_volume_m3.has_value());
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace pugs::volume
