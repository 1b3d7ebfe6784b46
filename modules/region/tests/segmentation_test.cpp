// Clustering: k-means++ on separated blobs, the silhouette against a direct evaluation and
// its choice of k, segmentation of a cloud by features and by position, the colour merges,
// determinism.
#include "pugs/region/segmentation.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "pugs/core/error.h"
#include "pugs/eval/adjusted_rand.h"

namespace pugs::region {
namespace {

std::vector<float> Blobs(int per_blob, int blobs, std::vector<int>* truth, unsigned seed = 3) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> g(0.f, 0.1f);
  std::vector<float> points;
  for (int b = 0; b < blobs; ++b)
    for (int i = 0; i < per_blob; ++i) {
      points.push_back(std::cos(2.f * b) * 2 + g(rng));
      points.push_back(std::sin(2.f * b) * 2 + g(rng));
      truth->push_back(b);
    }
  return points;
}

TEST(KMeans, RecoversSeparatedBlobs) {
  std::vector<int> truth;
  const std::vector<float> points = Blobs(100, 3, &truth);
  double inertia = 0;
  const std::vector<int> labels = KMeans(points, 2, 3, 2, 50, 1, nullptr, &inertia);
  EXPECT_DOUBLE_EQ(eval::AdjustedRandIndex(truth, labels), 1.0);
  EXPECT_LT(inertia, 300 * 2 * 0.1 * 0.1 * 1.5);
  EXPECT_EQ(labels, KMeans(points, 2, 3, 2, 50, 1));  // deterministic
}

TEST(MeanSilhouette, MatchesADirectEvaluation) {
  const std::vector<float> points = {0, 0, 1, 0, 5, 0, 6, 0, 6, 1};
  const std::vector<int> labels = {0, 0, 1, 1, 1};
  auto dist = [&](int i, int j) { return std::hypot(points[2 * i] - points[2 * j], points[2 * i + 1] - points[2 * j + 1]); };
  double expected = 0;
  for (int i = 0; i < 5; ++i) {
    double a = 0, b = 0;
    int na = 0, nb = 0;
    for (int j = 0; j < 5; ++j) {
      if (j == i) continue;
      if (labels[j] == labels[i]) a += dist(i, j), ++na;
      else b += dist(i, j), ++nb;
    }
    a /= na, b /= nb;
    expected += (b - a) / std::max(a, b);
  }
  EXPECT_NEAR(MeanSilhouette(points, 2, labels), expected / 5, 1e-6);
}

GaussianCloud ThreePartCloud(std::vector<int>* truth) {
  std::mt19937 rng(9);
  std::normal_distribution<float> g(0.f, 1.f);
  GaussianCloud cloud;
  for (int part = 0; part < 3; ++part)
    for (int i = 0; i < 200; ++i) {
      GaussianPoint p;
      p.x = part * 0.5f + 0.1f * g(rng);
      p.y = 0.1f * g(rng);
      p.z = 0.1f * g(rng);
      p.opacity = 3;
      for (int d = 0; d < kFeatureDim; ++d) p.feat[d] = (d % 3 == part ? 1.f : 0.f) + 0.15f * g(rng);
      cloud.push_back(p);
      truth->push_back(part);
    }
  return cloud;
}

TEST(SegmentGaussians, FeaturesAndPositionsFindThreeParts) {
  std::vector<int> truth;
  const GaussianCloud cloud = ThreePartCloud(&truth);
  SegmentOptions options;
  const Segmentation by_feature = SegmentGaussians(cloud, options);
  EXPECT_EQ(by_feature.clusters, 3);
  EXPECT_DOUBLE_EQ(eval::AdjustedRandIndex(truth, by_feature.labels), 1.0);
  EXPECT_EQ(by_feature.silhouette.size(), 7u);
  EXPECT_EQ(by_feature.counts, (std::vector<int>{200, 200, 200}));
  options.position_only = true;
  const Segmentation by_position = SegmentGaussians(cloud, options);
  EXPECT_EQ(by_position.clusters, 3);
  EXPECT_GT(eval::AdjustedRandIndex(truth, by_position.labels), 0.9);
  options.position_only = false;
  options.clusters = 2;
  options.vote_neighbours = 8;
  const Segmentation two = SegmentGaussians(cloud, options);
  EXPECT_EQ(two.clusters, 2);
  EXPECT_TRUE(two.silhouette.empty());
  EXPECT_EQ(two.labels, SegmentGaussians(cloud, options).labels);
}

TEST(SegmentGaussians, PositionsSplitARegionThatSpillsOntoAnotherPart) {
  // Part A at x = 0 with feature e0; part B at x = 1, half of it with e1 and half with a blend
  // 0.6 e0 + 0.4 e1 (the masks blurred A's region onto it). By features alone the blend is
  // nearer A (0.58 against 0.94); with the centres appended it is nearer the rest of B.
  std::mt19937 rng(5);
  std::normal_distribution<float> g(0.f, 1.f);
  GaussianCloud cloud;
  std::vector<int> truth;
  for (int part = 0; part < 2; ++part)
    for (int i = 0; i < 200; ++i) {
      GaussianPoint p;
      p.x = part + 0.05f * g(rng), p.y = 0.05f * g(rng), p.z = 0.05f * g(rng);
      p.opacity = 3;
      for (int d = 0; d < kFeatureDim; ++d) p.feat[d] = 0.01f * g(rng);
      if (part == 0)
        p.feat[0] += 1;
      else if (i % 2)
        p.feat[1] += 1;
      else
        p.feat[0] += 0.6f, p.feat[1] += 0.4f;
      cloud.push_back(p);
      truth.push_back(part);
    }
  SegmentOptions options;
  options.clusters = 2;
  options.position_weight = 0;
  EXPECT_LT(eval::AdjustedRandIndex(truth, SegmentGaussians(cloud, options).labels), 0.5);
  options.position_weight = SegmentOptions().position_weight;
  EXPECT_DOUBLE_EQ(eval::AdjustedRandIndex(truth, SegmentGaussians(cloud, options).labels), 1.0);
  options.position_weight = -1;
  EXPECT_THROW(SegmentGaussians(cloud, options), OptionError);
}

TEST(SegmentGaussians, MergesSameColouredRegions) {
  // Four feature regions; regions 0 and 2 red, 1 and 3 green: two parts by colour.
  std::mt19937 rng(4);
  std::normal_distribution<float> g(0.f, 1.f);
  GaussianCloud cloud;
  std::vector<int> colour;
  for (int region = 0; region < 4; ++region)
    for (int i = 0; i < 100; ++i) {
      GaussianPoint p;
      p.x = region + 0.1f * g(rng);
      p.opacity = 3;
      for (int d = 0; d < kFeatureDim; ++d) p.feat[d] = (d % 4 == region ? 1.f : 0.f) + 0.1f * g(rng);
      SetDcColour(p, region % 2 ? Eigen::Vector3f(0.1f, 0.8f, 0.1f) : Eigen::Vector3f(0.8f, 0.1f, 0.1f));
      cloud.push_back(p);
      colour.push_back(region % 2);
    }
  SegmentOptions options;
  options.clusters = 4;
  options.merge_chromaticity = 0;  // the Delta E merge alone
  EXPECT_EQ(SegmentGaussians(cloud, options).clusters, 4);
  options.merge_colour = 10;
  const Segmentation merged = SegmentGaussians(cloud, options);
  EXPECT_EQ(merged.regions, 4);
  EXPECT_EQ(merged.clusters, 2);
  EXPECT_DOUBLE_EQ(eval::AdjustedRandIndex(colour, merged.labels), 1.0);
  // CIELAB of white and mid grey (sRGB 0.5 -> L* 53.39).
  EXPECT_NEAR(SrgbToLab(Eigen::Vector3d(1, 1, 1))[0], 100.0, 1e-3);
  EXPECT_NEAR(SrgbToLab(Eigen::Vector3d(0.5, 0.5, 0.5))[0], 53.389, 1e-2);
  EXPECT_NEAR(SrgbToLab(Eigen::Vector3d(0.5, 0.5, 0.5))[1], 0.0, 1e-3);
}

TEST(SegmentGaussians, MergesOneColourSplitByShadingButNotGreys) {
  // Seven feature regions: one wood colour under three shadings (linear RGB scaled by 1, 0.55,
  // 0.3: Delta E over 30 apart), a blue of the middle one's brightness, two dark greys (a pan's
  // body and handle, Delta E about 11 apart), and a region mixing black and wood Gaussians
  // half and half (its mean colour has the wood's chromaticity; its Gaussians do not). Parts:
  // wood, blue, each grey, the mixture.
  const Eigen::Vector3d wood_linear(0.70, 0.47, 0.28);
  auto to_srgb = [](const Eigen::Vector3d& linear) {
    Eigen::Vector3f srgb;
    for (int c = 0; c < 3; ++c)
      srgb[c] = static_cast<float>(linear[c] <= 0.0031308 ? 12.92 * linear[c]
                                                          : 1.055 * std::pow(linear[c], 1 / 2.4) - 0.055);
    return srgb;
  };
  const std::vector<Eigen::Vector3f> colours = {to_srgb(wood_linear),
                                                to_srgb(0.55 * wood_linear),
                                                to_srgb(0.3 * wood_linear),
                                                to_srgb(Eigen::Vector3d(0.10, 0.20, 0.45)),
                                                Eigen::Vector3f(0.38f, 0.38f, 0.39f),
                                                Eigen::Vector3f(0.27f, 0.27f, 0.27f)};
  const std::vector<int> part_of_region = {0, 0, 0, 1, 2, 3, 4};
  std::mt19937 rng(5);
  std::normal_distribution<float> g(0.f, 1.f);
  GaussianCloud cloud;
  std::vector<int> truth, regions;
  for (int region = 0; region < 7; ++region)
    for (int i = 0; i < 100; ++i) {
      GaussianPoint p;
      p.x = region + 0.1f * g(rng);
      p.opacity = 3;
      for (int d = 0; d < kFeatureDim; ++d) p.feat[d] = (d % 7 == region ? 1.f : 0.f) + 0.1f * g(rng);
      SetDcColour(p, region < 6 ? colours[region]
                     : i % 2    ? colours[0]
                                : Eigen::Vector3f(0.02f, 0.02f, 0.02f));
      cloud.push_back(p);
      truth.push_back(part_of_region[region]);
      regions.push_back(region);
    }
  EXPECT_GT((SrgbToLab(colours[0].cast<double>()) - SrgbToLab(colours[2].cast<double>())).norm(), 30.0);
  SegmentOptions options;
  options.clusters = 7;
  const Segmentation merged = SegmentGaussians(cloud, options);
  EXPECT_EQ(merged.regions, 7);
  EXPECT_EQ(merged.clusters, 5);
  EXPECT_DOUBLE_EQ(eval::AdjustedRandIndex(truth, merged.labels), 1.0);
  // Off: the regions stay.
  options.merge_chromaticity = 0;
  EXPECT_DOUBLE_EQ(eval::AdjustedRandIndex(regions, SegmentGaussians(cloud, options).labels), 1.0);
  // Without the saturation gate the greys share a chromaticity and merge.
  options.merge_chromaticity = SegmentOptions().merge_chromaticity;
  options.merge_min_saturation = 0;
  EXPECT_EQ(SegmentGaussians(cloud, options).clusters, 4);
  options.merge_min_saturation = 1.5;
  EXPECT_THROW(SegmentGaussians(cloud, options), OptionError);
  options.merge_min_saturation = SegmentOptions().merge_min_saturation;
  options.merge_chromaticity = -0.1;
  EXPECT_THROW(SegmentGaussians(cloud, options), OptionError);
  EXPECT_NEAR(SrgbToLinear(Eigen::Vector3d(0.5, 1.0, 0.0))[0], 0.21404, 1e-4);
}

TEST(SegmentGaussians, RefusesUntrainedFeaturesAndTooManyClusters) {
  GaussianCloud cloud;
  for (int i = 0; i < 5; ++i) {
    GaussianPoint p;
    p.x = float(i);
    cloud.push_back(p);
  }
  SegmentOptions options;
  EXPECT_THROW(SegmentGaussians(cloud, options), DataError);
  options.position_only = true;
  options.clusters = 9;
  EXPECT_THROW(SegmentGaussians(cloud, options), OptionError);
  EXPECT_THROW(SegmentGaussians(GaussianCloud(), options), DataError);
}

}  // namespace
}  // namespace pugs::region
