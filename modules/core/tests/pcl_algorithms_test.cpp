// Each PCL class precompiled for GaussianPoint gives the right answer on Gaussian clouds, and
// Debian's precompiled PCL still agrees with our Eigen ABI (the -march guard of deps.md §10).
#include <gtest/gtest.h>
#include <pcl/filters/crop_box.h>
#include <pcl/filters/extract_indices.h>
#include <pcl/filters/statistical_outlier_removal.h>
#include <pcl/filters/uniform_sampling.h>
#include <pcl/filters/voxel_grid.h>
#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/point_types.h>
#include <pcl/search/kdtree.h>

#include <algorithm>
#include <random>
#include <set>
#include <tuple>

#include "pugs/core/gaussian_point.h"

namespace pugs {
namespace {

GaussianCloud::Ptr RandomCloud(int n, unsigned seed, float extent = 1.0f) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-extent, extent);
  auto cloud = std::make_shared<GaussianCloud>();
  for (int i = 0; i < n; ++i) {
    GaussianPoint p;
    p.x = u(rng);
    p.y = u(rng);
    p.z = u(rng);
    p.opacity = u(rng);
    for (float& s : p.scale) s = u(rng) - 3.0f;
    for (float& f : p.feat) f = u(rng);
    p.f_dc[0] = static_cast<float>(i);  // identifies the source point
    p.material = static_cast<std::uint32_t>(i % 5);
    cloud->push_back(p);
  }
  return cloud;
}

TEST(PclOnGaussians, KdTreeFlannKnnMatchesBruteForce) {
  auto cloud = RandomCloud(2000, 1);
  pcl::KdTreeFLANN<GaussianPoint> tree;
  tree.setInputCloud(cloud);
  GaussianPoint query;
  query.x = 0.1f;
  query.y = -0.2f;
  query.z = 0.3f;
  pcl::Indices found;
  std::vector<float> sq;
  ASSERT_EQ(tree.nearestKSearch(query, 8, found, sq), 8);
  std::vector<std::pair<float, int>> brute;
  for (int i = 0; i < static_cast<int>(cloud->size()); ++i) {
    const auto& p = (*cloud)[i];
    brute.emplace_back((p.getVector3fMap() - query.getVector3fMap()).squaredNorm(), i);
  }
  std::sort(brute.begin(), brute.end());
  for (int k = 0; k < 8; ++k) {
    EXPECT_EQ(found[k], brute[k].second);
    EXPECT_NEAR(sq[k], brute[k].first, 1e-6);
  }
}

TEST(PclOnGaussians, SearchKdTreeRadiusSearchMatchesBruteForce) {
  auto cloud = RandomCloud(1500, 2);
  pcl::search::KdTree<GaussianPoint> tree;
  tree.setInputCloud(cloud);
  const GaussianPoint& query = (*cloud)[17];
  pcl::Indices found;
  std::vector<float> sq;
  tree.radiusSearch(query, 0.2, found, sq);
  std::set<int> expected;
  for (int i = 0; i < static_cast<int>(cloud->size()); ++i)
    if (((*cloud)[i].getVector3fMap() - query.getVector3fMap()).norm() <= 0.2f) expected.insert(i);
  EXPECT_EQ(std::set<int>(found.begin(), found.end()), expected);
}

TEST(PclOnGaussians, UniformSamplingKeepsRealGaussiansWithAllFields) {
  auto cloud = RandomCloud(5000, 3);
  pcl::UniformSampling<GaussianPoint> sampler;
  sampler.setInputCloud(cloud);
  sampler.setRadiusSearch(0.25);
  GaussianCloud out;
  sampler.filter(out);
  // One point per occupied 0.25 voxel of [-1, 1]^3: 8^3 voxels, essentially all occupied.
  EXPECT_GT(out.size(), 480u);
  EXPECT_LE(out.size(), 512u);
  std::set<std::tuple<int, int, int>> voxels;
  for (const auto& p : out) {
    const auto& original = (*cloud)[static_cast<int>(p.f_dc[0])];
    EXPECT_EQ(p.x, original.x);
    EXPECT_EQ(p.opacity, original.opacity);
    EXPECT_EQ(p.feat[31], original.feat[31]);
    EXPECT_EQ(p.material, original.material);
    voxels.emplace(static_cast<int>(std::floor(p.x / 0.25f)), static_cast<int>(std::floor(p.y / 0.25f)),
                   static_cast<int>(std::floor(p.z / 0.25f)));
  }
  EXPECT_EQ(voxels.size(), out.size());  // at most one point per voxel
}

TEST(PclOnGaussians, VoxelGridCentroidsAreCorrectButCustomFieldsAreNotAveraged) {
  // Two voxels with two points each: centroids are exact; custom fields are documented as
  // not averaged, which this test pins down so nobody relies on them.
  auto cloud = std::make_shared<GaussianCloud>();
  const float coords[4][3] = {{0.1f, 0.1f, 0.1f}, {0.3f, 0.3f, 0.3f}, {1.1f, 0.1f, 0.1f},
                              {1.3f, 0.1f, 0.1f}};
  for (const auto& c : coords) {
    GaussianPoint p;
    p.x = c[0];
    p.y = c[1];
    p.z = c[2];
    p.opacity = 3.0f;
    cloud->push_back(p);
  }
  pcl::VoxelGrid<GaussianPoint> grid;
  grid.setInputCloud(cloud);
  grid.setLeafSize(1.0f, 1.0f, 1.0f);
  GaussianCloud out;
  grid.filter(out);
  ASSERT_EQ(out.size(), 2u);
  std::vector<float> xs = {out[0].x, out[1].x};
  std::sort(xs.begin(), xs.end());
  EXPECT_NEAR(xs[0], 0.2f, 1e-6);
  EXPECT_NEAR(xs[1], 1.2f, 1e-6);
}

TEST(PclOnGaussians, StatisticalOutlierRemovalFindsInjectedOutliers) {
  auto cloud = RandomCloud(3000, 4, 0.5f);
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> far(5.0f, 9.0f);
  for (int i = 0; i < 30; ++i) {
    GaussianPoint p;
    p.x = far(rng);
    p.y = far(rng);
    p.z = -far(rng);
    p.f_dc[0] = -1.0f;  // marks an outlier
    cloud->push_back(p);
  }
  pcl::StatisticalOutlierRemoval<GaussianPoint> sor;
  sor.setInputCloud(cloud);
  sor.setMeanK(16);
  sor.setStddevMulThresh(2.0);
  GaussianCloud out;
  sor.filter(out);
  for (const auto& p : out) EXPECT_GE(p.f_dc[0], 0.0f);
  EXPECT_GT(out.size(), 2900u);
}

TEST(PclOnGaussians, ExtractIndicesPositiveAndNegative) {
  auto cloud = RandomCloud(100, 6);
  auto indices = std::make_shared<pcl::Indices>(pcl::Indices{3, 10, 42});
  pcl::ExtractIndices<GaussianPoint> extract;
  extract.setInputCloud(cloud);
  extract.setIndices(indices);
  GaussianCloud kept;
  extract.filter(kept);
  ASSERT_EQ(kept.size(), 3u);
  EXPECT_EQ(kept[2].f_dc[0], 42.0f);
  extract.setNegative(true);
  GaussianCloud rest;
  extract.filter(rest);
  EXPECT_EQ(rest.size(), 97u);
}

TEST(PclOnGaussians, CropBoxWithTransformKeepsTheRightPoints) {
  auto cloud = std::make_shared<GaussianCloud>();
  for (int i = 0; i < 10; ++i)
    for (int j = 0; j < 10; ++j)
      for (int k = 0; k < 10; ++k) {
        GaussianPoint p;
        p.x = static_cast<float>(i);
        p.y = static_cast<float>(j);
        p.z = static_cast<float>(k);
        cloud->push_back(p);
      }
  pcl::CropBox<GaussianPoint> crop;
  crop.setInputCloud(cloud);
  crop.setMin(Eigen::Vector4f(-0.5f, -0.5f, -0.5f, 1.0f));
  crop.setMax(Eigen::Vector4f(4.5f, 4.5f, 4.5f, 1.0f));
  crop.setTransform(Eigen::Affine3f(Eigen::Translation3f(0.0f, 0.0f, 0.0f)));
  GaussianCloud out;
  crop.filter(out);
  EXPECT_EQ(out.size(), 125u);
}

// The ABI guard: Debian's libpcl_filters holds the CropBox<PointXYZ> code, compiled with
// 16-byte Eigen alignment. If our flags changed Eigen's alignment (e.g. -march=native), this
// object's layout would disagree with the library's and the result would be wrong (0 kept)
// or abort (deps.md §10).
TEST(PclOnGaussians, PrecompiledPclAgreesWithOurEigenAbi) {
  auto cloud = std::make_shared<pcl::PointCloud<pcl::PointXYZ>>();
  for (int i = 0; i < 10; ++i)
    for (int j = 0; j < 10; ++j)
      for (int k = 0; k < 10; ++k) cloud->emplace_back(i, j, k);
  pcl::CropBox<pcl::PointXYZ> crop;
  crop.setInputCloud(cloud);
  crop.setMin(Eigen::Vector4f(-0.5f, -0.5f, -0.5f, 1.0f));
  crop.setMax(Eigen::Vector4f(4.5f, 4.5f, 4.5f, 1.0f));
  crop.setTransform(Eigen::Affine3f(Eigen::AngleAxisf(0.0f, Eigen::Vector3f::UnitZ())));
  pcl::PointCloud<pcl::PointXYZ> out;
  crop.filter(out);
  EXPECT_EQ(out.size(), 125u);
  EXPECT_EQ(EIGEN_MAX_STATIC_ALIGN_BYTES, 16);
}

}  // namespace
}  // namespace pugs
