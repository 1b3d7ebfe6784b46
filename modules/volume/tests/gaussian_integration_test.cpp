#include "pugs/volume/gaussian_integration.h"

#include <gtest/gtest.h>

#include <algorithm>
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
  // A materials.json must be well formed; a bare answer is read as pugs_vlm --response reads
  // it, which swaps a range written high-low (with a warning).
  WriteTextAtomically(
      bad, R"({"format": "pugs.materials/1", "materials": [{"name": "wood", "density_kg_m3": [800, 600]}],
                               "provenance": {}})");
  EXPECT_THROW(LoadMaterialCandidates(bad), DataError);
  WriteTextAtomically(
      bad, R"({"format": "pugs.materials/9", "materials": [{"name": "wood", "density_kg_m3": [600, 800]}],
                               "provenance": {}})");
  EXPECT_THROW(LoadMaterialCandidates(bad), DataError);
  WriteTextAtomically(bad, R"({"materials": [{"name": "wood", "density_kg_m3": [800, 600]}]})");
  EXPECT_DOUBLE_EQ(LoadMaterialCandidates(bad).density_kg_m3[0].low, 600.0);
  WriteTextAtomically(bad, R"({"materials": []})");
  EXPECT_THROW(LoadMaterialCandidates(bad), DataError);
  WriteTextAtomically(bad, "{ not json");
  EXPECT_THROW(LoadMaterialCandidates(bad), DataError);
  WriteTextAtomically(bad, R"({"materials": [{"name": "wood", "density_kg_m3": [600, 800]}], "pure_volume_m3": null})");
  EXPECT_FALSE(LoadMaterialCandidates(bad).pure_volume_m3.has_value());
  std::filesystem::remove_all(dir);
}

// Plate-model weights: each surface voxel takes its nearest Gaussian's probabilities, material
// k weighs (its voxels) x (its thickness midpoint). Hand-computed.
TEST(SurfaceThickness, WeightsSurfaceVoxelsByTheNearestGaussianAndTheThickness) {
  GaussianCloud cloud;
  cloud.push_back(test::Isotropic({0, 0, 0}, 0.01));
  cloud.push_back(test::Isotropic({1, 0, 0}, 0.01));
  cloud.push_back(test::Isotropic({0.5, 0, 0}, 0.01));  // no probabilities: skipped
  cloud[0].mat_prob[0] = 1.0f;
  cloud[1].mat_prob[0] = 0.5f, cloud[1].mat_prob[1] = 0.5f;
  MaterialCandidates materials;
  materials.names = {"wood", "steel"};
  materials.density_kg_m3 = {{600, 800}, {7500, 8100}};
  materials.thickness_m = {Interval{0.02, 0.04}, Interval{0.001, 0.003}};
  // Three voxels next to the wood Gaussian, two next to the half-and-half one (0.45 is nearer to
  // the first than to the third: the unlabelled one does not count).
  const std::vector<Eigen::Vector3f> voxels = {{0.0f, 0.01f, 0}, {0.01f, 0, 0}, {0.45f, 0, 0}, {0.99f, 0, 0}, {1.0f, 0.02f, 0}};
  const auto plate = SurfaceThicknessWeightedDensity(voxels, cloud, materials);
  ASSERT_TRUE(plate.has_value());
  const double wood = 3 * 0.03 + 2 * 0.5 * 0.03, steel = 2 * 0.5 * 0.002;
  EXPECT_EQ(plate->surface_voxels, 5u);
  ASSERT_EQ(plate->fraction.size(), 2u);
  EXPECT_NEAR(plate->fraction[0], wood / (wood + steel), 1e-6);
  EXPECT_NEAR(plate->fraction[1], steel / (wood + steel), 1e-6);
  EXPECT_NEAR(plate->mean_density_kg_m3.low, (wood * 600 + steel * 7500) / (wood + steel), 1e-3);
  EXPECT_NEAR(plate->mean_density_kg_m3.high, (wood * 800 + steel * 8100) / (wood + steel), 1e-3);
  // No thickness for some material, no voxels, no probabilities: none.
  MaterialCandidates no_thickness = materials;
  no_thickness.thickness_m[1].reset();
  EXPECT_FALSE(SurfaceThicknessWeightedDensity(voxels, cloud, no_thickness).has_value());
  EXPECT_FALSE(SurfaceThicknessWeightedDensity({}, cloud, materials).has_value());
  GaussianCloud unlabelled = cloud;
  for (auto& p : unlabelled) std::fill(std::begin(p.mat_prob), std::end(p.mat_prob), 0.0f);
  EXPECT_FALSE(SurfaceThicknessWeightedDensity(voxels, unlabelled, materials).has_value());
}

// With the enclosed voxels, a material weighs the smaller of its plate volume (surface voxels
// x h^2 x thickness) and its labelled solid. A 3-voxel-thick wood slab has both faces on the
// surface, so area x thickness counts it about twice: its solid bounds it. A closed steel box
// (a tube's section) encloses far more air than its 2 mm walls: its plate volume stays.
TEST(SurfaceThickness, ThePlateVolumeIsBoundedByTheLabelledSolid) {
  const double h = 0.01;
  std::vector<Eigen::Vector3f> surface, enclosed;
  // Voxels [x0, x0 + nx) x [0, ny) x [0, nz) (in voxels); the surface ones have a face
  // neighbour outside the block.
  auto block = [&](int x0, int nx, int ny, int nz) {
    for (int i = 0; i < nx; ++i)
      for (int j = 0; j < ny; ++j)
        for (int l = 0; l < nz; ++l) {
          const Eigen::Vector3f c(float((x0 + i + 0.5) * h), float((j + 0.5) * h), float((l + 0.5) * h));
          enclosed.push_back(c);
          if (i == 0 || j == 0 || l == 0 || i == nx - 1 || j == ny - 1 || l == nz - 1) surface.push_back(c);
        }
  };
  block(0, 20, 20, 3);  // wood slab 0.2 x 0.2 x 0.03 m: 1200 voxels, 800 + 76 on the surface
  ASSERT_EQ(surface.size(), 876u);
  block(50, 10, 10, 10);  // steel box 0.1 m: 1000 voxels, 1000 - 8^3 = 488 on the surface
  ASSERT_EQ(surface.size(), 876u + 488u);
  GaussianCloud cloud;
  cloud.push_back(test::Isotropic({0.1, 0.1, 0.015}, 0.01));
  cloud.push_back(test::Isotropic({0.55, 0.05, 0.05}, 0.01));
  cloud[0].mat_prob[0] = 1.0f;
  cloud[1].mat_prob[1] = 1.0f;
  MaterialCandidates materials;
  materials.names = {"wood", "steel"};
  materials.density_kg_m3 = {{600, 800}, {7500, 8100}};
  materials.thickness_m = {Interval{0.03, 0.03}, Interval{0.001, 0.003}};
  const double voxel_m3 = h * h * h;
  const auto plate = SurfaceThicknessWeightedDensity(surface, cloud, materials, h, &enclosed, voxel_m3);
  ASSERT_TRUE(plate.has_value());
  ASSERT_EQ(plate->plate_volume_m3.size(), 2u);
  EXPECT_NEAR(plate->plate_volume_m3[0], 876 * h * h * 0.03, 1e-12);
  EXPECT_NEAR(plate->plate_volume_m3[1], 488 * h * h * 0.002, 1e-12);
  EXPECT_NEAR(plate->solid_volume_m3[0], 1200 * voxel_m3, 1e-12);
  EXPECT_NEAR(plate->solid_volume_m3[1], 1000 * voxel_m3, 1e-12);
  EXPECT_TRUE(plate->bounded_by_solid[0]);
  EXPECT_FALSE(plate->bounded_by_solid[1]);
  const double wood = 1200 * voxel_m3, steel = 488 * h * h * 0.002;
  EXPECT_NEAR(plate->fraction[0], wood / (wood + steel), 1e-9);
  EXPECT_NEAR(plate->mean_density_kg_m3.low, (wood * 600 + steel * 7500) / (wood + steel), 1e-6);
  EXPECT_NEAR(plate->mean_density_kg_m3.high, (wood * 800 + steel * 8100) / (wood + steel), 1e-6);
  // Without the solid the weights are the plate volumes, as before.
  const auto unbounded = SurfaceThicknessWeightedDensity(surface, cloud, materials);
  ASSERT_TRUE(unbounded.has_value());
  EXPECT_TRUE(unbounded->solid_volume_m3.empty());
  const double wood_plate = 876 * 0.03, steel_plate = 488 * 0.002;
  EXPECT_NEAR(unbounded->fraction[0], wood_plate / (wood_plate + steel_plate), 1e-9);
}

}  // namespace
}  // namespace pugs::volume
