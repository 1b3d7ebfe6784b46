// SourceSampler and ComputeRobustBounds on hand-built clouds with known answers, and the
// sampler against a brute-force reference.
#include <gtest/gtest.h>

#include <map>
#include <random>
#include <tuple>

#include "pugs/core/error.h"
#include "pugs/core/gaussian_point.h"
#include "pugs/filters/robust_bounds.h"
#include "pugs/filters/source_sampler.h"

namespace pugs::filters {
namespace {

GaussianPoint At(float x, float y, float z) {
  GaussianPoint p;
  p.x = x;
  p.y = y;
  p.z = z;
  return p;
}

TEST(RobustBounds, IgnoresFloatersAndNonFinitePoints) {
  GaussianCloud cloud;
  for (int i = 0; i <= 100; ++i) cloud.push_back(At(i * 0.01f, 0.f, 0.f));  // x in [0, 1]
  cloud.push_back(At(50.f, 0.f, 0.f));                                      // a floater
  cloud.push_back(At(std::numeric_limits<float>::quiet_NaN(), 0.f, 0.f));
  const RobustBounds full = ComputeRobustBounds(cloud, nullptr, 0.0);
  EXPECT_EQ(full.points, 102u);
  EXPECT_FLOAT_EQ(full.max.x(), 50.f);
  EXPECT_FLOAT_EQ(full.min.x(), 0.f);
  // 102 finite points: the 99th percentile is element ceil(0.99 * 101) = 100 of the sorted x,
  // i.e. 1.0: the floater is out.
  const RobustBounds robust = ComputeRobustBounds(cloud, nullptr, 0.01);
  EXPECT_FLOAT_EQ(robust.max.x(), 1.0f);
  EXPECT_FLOAT_EQ(robust.min.x(), 0.01f);  // element floor(0.01 * 101) = 1
  EXPECT_NEAR(robust.Diagonal(), 0.99, 1e-6);
  const pcl::Indices some = {0, 100};
  EXPECT_NEAR(ComputeRobustBounds(cloud, &some, 0.0).Diagonal(), 1.0, 1e-6);
  EXPECT_EQ(ComputeRobustBounds(GaussianCloud(), nullptr).points, 0u);
  EXPECT_THROW(ComputeRobustBounds(cloud, nullptr, 0.5), std::invalid_argument);
}

TEST(SourceSampler, KeepsTheRealGaussianNearestEachVoxelCentroid) {
  // Two voxels of edge 1 (absolute): points at x = 0.1, 0.2, 0.6 (centroid 0.3 -> 0.2) and
  // x = 1.5, 1.9 (centroid 1.7 -> 1.5 or 1.9: 1.5 is 0.2 away, 1.9 is 0.2 away; make it 1.55).
  GaussianCloud::Ptr cloud(new GaussianCloud);
  for (const float x : {0.1f, 0.2f, 0.6f, 1.55f, 1.9f}) {
    GaussianPoint p = At(x, 0.f, 0.f);
    p.opacity = x;  // a field VoxelGrid would lose
    p.feat[7] = 10 * x;
    cloud->push_back(p);
  }
  SourceSampler<GaussianPoint> sampler;
  sampler.setInputCloud(cloud);
  sampler.setVoxelSize(1.0);
  GaussianCloud out;
  sampler.filter(out);
  ASSERT_EQ(out.size(), 2u);
  EXPECT_FLOAT_EQ(out[0].x, 0.2f);
  EXPECT_FLOAT_EQ(out[0].opacity, 0.2f);
  EXPECT_FLOAT_EQ(out[0].feat[7], 2.f);
  // Voxel 2 centroid (1.55 + 1.9) / 2 = 1.725: nearest is 1.55 (0.175) over 1.9 (0.175)...
  // both 0.175 away in exact arithmetic; floats decide, so check it is one of them.
  EXPECT_TRUE(out[1].x == 1.55f || out[1].x == 1.9f);
  EXPECT_EQ(sampler.getSampledIndices()[0], 1);
  EXPECT_EQ(sampler.getOccupiedVoxels(), 2u);
  EXPECT_DOUBLE_EQ(sampler.getUsedVoxelSize(), 1.0);
}

TEST(SourceSampler, RelativeVoxelSizeUsesTheRobustDiagonal) {
  GaussianCloud::Ptr cloud(new GaussianCloud);
  for (int i = 0; i <= 200; ++i) cloud->push_back(At(i * 0.005f, 0.f, 0.f));  // x in [0, 1]
  cloud->push_back(At(1000.f, 0.f, 0.f));                                     // floater
  SourceSampler<GaussianPoint> sampler;
  sampler.setInputCloud(cloud);
  sampler.setRelativeVoxelSize(0.1);
  GaussianCloud out;
  sampler.filter(out);
  EXPECT_NEAR(sampler.getUsedVoxelSize(), 0.1 * sampler.getBounds().Diagonal(), 1e-12);
  EXPECT_LT(sampler.getBounds().Diagonal(), 1.01);
  // 10 or 11 voxels on [0, 1] plus the floater's own voxel.
  EXPECT_GE(out.size(), 11u);
  EXPECT_LE(out.size(), 13u);
  sampler.setBoundsFraction(0.0);  // the reference's full box: the floater inflates the voxel
  sampler.filter(out);
  EXPECT_NEAR(sampler.getUsedVoxelSize(), 100.0, 1e-3);
  EXPECT_EQ(out.size(), 2u);
}

TEST(SourceSampler, DeduplicatesSnappedPointsAndHonoursIndices) {
  // A dense cluster and one far point: with a voxel edge 0.3 the far point's voxel centroid is
  // itself; the unique flag never drops distinct Gaussians.
  GaussianCloud::Ptr cloud(new GaussianCloud);
  for (int i = 0; i < 10; ++i) cloud->push_back(At(0.01f * i, 0.f, 0.f));
  cloud->push_back(At(5.f, 5.f, 5.f));
  SourceSampler<GaussianPoint> sampler;
  sampler.setInputCloud(cloud);
  sampler.setVoxelSize(0.3);
  pcl::IndicesPtr indices(new pcl::Indices{0, 1, 2});
  sampler.setIndices(indices);
  GaussianCloud out;
  sampler.filter(out);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_FLOAT_EQ(out[0].x, 0.01f);  // centroid 0.01 of the three indexed points
}

TEST(SourceSampler, RefusesInsteadOfPassingThrough) {
  GaussianCloud::Ptr cloud(new GaussianCloud);
  cloud->push_back(At(1.f, 1.f, 1.f));
  cloud->push_back(At(1.f, 1.f, 1.f));
  SourceSampler<GaussianPoint> sampler;
  sampler.setInputCloud(cloud);
  GaussianCloud out;
  EXPECT_THROW(sampler.filter(out), DataError);  // zero diagonal, relative voxel size
  sampler.setVoxelSize(0.1);
  sampler.filter(out);
  EXPECT_EQ(out.size(), 1u);
  cloud->push_back(At(1e6f, 0.f, 0.f));
  sampler.setVoxelSize(1e-6);
  EXPECT_THROW(sampler.filter(out), DataError);  // voxel coordinates would overflow
  sampler.setVoxelSize(-1.0);
  EXPECT_THROW(sampler.filter(out), OptionError);
  GaussianCloud::Ptr nan_cloud(new GaussianCloud);
  nan_cloud->push_back(At(std::numeric_limits<float>::quiet_NaN(), 0.f, 0.f));
  SourceSampler<GaussianPoint> nan_sampler;
  nan_sampler.setInputCloud(nan_cloud);
  EXPECT_THROW(nan_sampler.filter(out), DataError);
}

TEST(SourceSampler, MatchesBruteForceReference) {
  std::mt19937 rng(7);
  std::normal_distribution<float> n(0.f, 0.3f);
  GaussianCloud::Ptr cloud(new GaussianCloud);
  for (int i = 0; i < 3000; ++i) cloud->push_back(At(n(rng), n(rng), 0.5f * n(rng)));
  SourceSampler<GaussianPoint> sampler;
  sampler.setInputCloud(cloud);
  sampler.setVoxelSize(0.15);
  GaussianCloud out;
  sampler.filter(out);
  // Reference: group by voxel (same origin: the min corner), centroid, brute nearest.
  double lo[3] = {1e30, 1e30, 1e30};
  for (const auto& p : *cloud) {
    lo[0] = std::min<double>(lo[0], p.x);
    lo[1] = std::min<double>(lo[1], p.y);
    lo[2] = std::min<double>(lo[2], p.z);
  }
  std::map<std::tuple<int, int, int>, std::pair<Eigen::Vector3d, int>> voxels;
  for (const auto& p : *cloud) {
    const auto key = std::make_tuple(int(std::floor((p.x - lo[0]) / 0.15)), int(std::floor((p.y - lo[1]) / 0.15)),
                                     int(std::floor((p.z - lo[2]) / 0.15)));  // double, as the filter
    auto [it, inserted] = voxels.try_emplace(key, Eigen::Vector3d::Zero(), 0);
    auto& v = it->second;
    v.first += Eigen::Vector3d(p.x, p.y, p.z);
    ++v.second;
  }
  // Per voxel, the Gaussians nearest its centroid (ties are exact: a voxel of two points has
  // its centroid midway between them, so accept any of the tied ones).
  const std::set<int> got(sampler.getSampledIndices().begin(), sampler.getSampledIndices().end());
  EXPECT_EQ(got.size(), sampler.getSampledIndices().size());  // unique
  std::set<int> any_candidate;
  std::size_t voxels_met = 0;
  for (const auto& [key, v] : voxels) {
    const Eigen::Vector3d c = v.first / v.second;
    std::vector<double> d(cloud->size());
    for (std::size_t i = 0; i < cloud->size(); ++i) {
      const auto& p = (*cloud)[i];
      d[i] = (Eigen::Vector3d(p.x, p.y, p.z) - c).norm();
    }
    const double best = *std::min_element(d.begin(), d.end());
    bool met = false;
    for (std::size_t i = 0; i < d.size(); ++i) {
      if (d[i] > best + 1e-6) continue;
      any_candidate.insert(static_cast<int>(i));
      met |= got.count(static_cast<int>(i)) > 0;
    }
    voxels_met += met;
  }
  EXPECT_EQ(voxels_met, voxels.size());
  for (const int i : got) EXPECT_TRUE(any_candidate.count(i)) << i;
  EXPECT_EQ(sampler.getOccupiedVoxels(), voxels.size());
}

}  // namespace
}  // namespace pugs::filters
