// MaterialPropagation and the material fields: hand-built sources and targets with known
// answers, softmax and temperature edge cases, the blocked implementation against a
// brute-force reference, and every bad input refused or handled as documented.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "pugs/core/error.h"
#include "pugs/filters/material_fields.h"
#include "pugs/filters/material_propagation.h"

namespace pugs::filters {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

std::vector<vlm::Material> TwoMaterials() {
  vlm::Material wood, steel;
  wood.name = "wood";
  wood.density_kg_m3 = {600, 800};
  wood.friction = vlm::Range{0.3, 0.5};
  steel.name = "steel";
  steel.density_kg_m3 = {7800, 7900};
  steel.youngs_modulus_gpa = vlm::Range{190, 210};
  return {wood, steel};
}

GaussianPoint Point(float x, float opacity, std::initializer_list<float> feature) {
  GaussianPoint p;
  p.x = x;
  p.y = p.z = 0.f;
  p.opacity = Logit(opacity);
  int d = 0;
  for (const float f : feature) p.feat[d++] = f;
  return p;
}

GaussianPoint Source(float x, std::initializer_list<float> feature, float p0, float p1) {
  GaussianPoint p = Point(x, 0.99f, feature);
  p.mat_prob[0] = p0;
  p.mat_prob[1] = p1;
  return p;
}

TEST(Softmax, EdgeCases) {
  EXPECT_TRUE(Softmax({}, 0.1).empty());
  const auto one = Softmax({3.0}, 0.1);
  EXPECT_DOUBLE_EQ(one[0], 1.0);
  const auto p = Softmax({1.0, 0.0}, 0.5);
  EXPECT_NEAR(p[0], std::exp(2.0) / (std::exp(2.0) + 1.0), 1e-15);
  // Huge logits and tiny temperatures do not overflow: the maximum is subtracted first.
  const auto huge = Softmax({1e300, 1e300 - 1e285}, 1e-300);
  EXPECT_DOUBLE_EQ(huge[0], 1.0);
  EXPECT_DOUBLE_EQ(huge[1], 0.0);
  const auto tiny_t = Softmax({0.5, 0.50001, 0.2}, 1e-12);
  EXPECT_DOUBLE_EQ(tiny_t[1], 1.0);
  // Equal logits share equally at any temperature; a huge temperature tends to uniform.
  const auto tie = Softmax({2.0, 2.0}, 1e-9);
  EXPECT_DOUBLE_EQ(tie[0], 0.5);
  const auto flat = Softmax({1.0, 0.0, -1.0}, 1e12);
  for (const double v : flat) EXPECT_NEAR(v, 1.0 / 3.0, 1e-9);
  // Infinite logits: +inf share the mass; all -inf is uniform.
  const auto inf = Softmax({kInf, 1.0, kInf}, 0.1);
  EXPECT_DOUBLE_EQ(inf[0], 0.5);
  EXPECT_DOUBLE_EQ(inf[1], 0.0);
  const auto minus = Softmax({-kInf, -kInf}, 0.1);
  EXPECT_DOUBLE_EQ(minus[0], 0.5);
  EXPECT_THROW(Softmax({kNaN, 1.0}, 0.1), std::invalid_argument);
  EXPECT_THROW(Softmax({1.0}, 0.0), std::invalid_argument);
  EXPECT_THROW(Softmax({1.0}, -1.0), std::invalid_argument);
  EXPECT_THROW(Softmax({1.0}, kInf), std::invalid_argument);
}

TEST(MaterialFields, RangesFromProbabilities) {
  const auto materials = TwoMaterials();
  GaussianPoint p;
  ASSERT_TRUE(SetMaterialProbabilities(p, {3.0, 1.0}, materials));  // normalised to 0.75, 0.25
  EXPECT_FLOAT_EQ(p.mat_prob[0], 0.75f);
  EXPECT_FLOAT_EQ(p.mat_prob[1], 0.25f);
  EXPECT_FLOAT_EQ(p.mat_prob[2], 0.f);
  EXPECT_EQ(p.material, 0u);
  EXPECT_FLOAT_EQ(p.density[0], 0.75f * 600 + 0.25f * 7800);
  EXPECT_FLOAT_EQ(p.density[1], 0.75f * 800 + 0.25f * 7900);
  // Friction: only wood has it, and wood is the most probable: wood's range (renormalised).
  EXPECT_FLOAT_EQ(p.friction[0], 0.3f);
  EXPECT_FLOAT_EQ(p.friction[1], 0.5f);
  // Young's modulus: the most probable material (wood) has none: unknown.
  EXPECT_FLOAT_EQ(p.young[0], 0.f);
  EXPECT_FLOAT_EQ(p.hardness[1], 0.f);
  ASSERT_TRUE(SetMaterialProbabilities(p, {0.2, 0.8}, materials));
  EXPECT_EQ(p.material, 1u);
  EXPECT_FLOAT_EQ(p.young[0], 190.f);
  EXPECT_FLOAT_EQ(p.friction[0], 0.f);
  EXPECT_FALSE(MaterialIsTied(p));
  // Ties: the lowest index, and said to be tied.
  ASSERT_TRUE(SetMaterialProbabilities(p, {0.5, 0.5}, materials));
  EXPECT_EQ(p.material, 0u);
  EXPECT_TRUE(MaterialIsTied(p));
  ASSERT_TRUE(SetMaterialProbabilities(p, {0.5 + 1e-4, 0.5 - 1e-4}, materials));
  EXPECT_FALSE(MaterialIsTied(p));
  ASSERT_TRUE(SetMaterialProbabilities(p, {1.0}, {materials[0]}));
  EXPECT_FALSE(MaterialIsTied(p)) << "one candidate is never tied";
  // Zero, negative, NaN or wrong-length probabilities clear the point.
  for (const auto& bad : std::vector<std::vector<double>>{{0, 0}, {-1, 2}, {kNaN, 1}, {1}}) {
    EXPECT_FALSE(SetMaterialProbabilities(p, bad, materials));
    EXPECT_EQ(p.material, kNoMaterial);
    EXPECT_FALSE(MaterialIsTied(p));
    EXPECT_FLOAT_EQ(p.mat_prob[0], 0.f);
    EXPECT_FLOAT_EQ(p.density[1], 0.f);
  }
}

TEST(MaterialFields, CandidateChecks) {
  EXPECT_THROW(CheckMaterialCandidates({}, "m.json"), DataError);
  std::vector<vlm::Material> nine(9, TwoMaterials()[0]);
  try {
    CheckMaterialCandidates(nine, "m.json");
    ADD_FAILURE();
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("at most 8"), std::string::npos);
  }
  auto bad = TwoMaterials();
  bad[1].density_kg_m3 = {900, 800};
  EXPECT_THROW(CheckMaterialCandidates(bad, "m.json"), DataError);
  EXPECT_NO_THROW(CheckMaterialCandidates(TwoMaterials(), "m.json"));
}

class Propagation : public ::testing::Test {
 protected:
  void SetUp() override {
    sources_.reset(new GaussianCloud);
    sources_->push_back(Source(0.f, {1, 0}, 1, 0));   // wood, feature e1
    sources_->push_back(Source(10.f, {0, 1}, 0, 1));  // steel, feature e2
    targets_.reset(new GaussianCloud);
    targets_->push_back(Point(9.f, 0.99f, {0.9f, 0.1f}));  // 0: near steel in xyz, wood in feature
    targets_->push_back(Point(1.f, 0.99f, {0.2f, 0.7f}));  // 1: near wood in xyz, steel in feature
    targets_->push_back(Point(5.f, 0.5f, {1, 0}));         // 2: not opaque: no target
    targets_->push_back(Point(2.f, 0.99f, {0, 0}));        // 3: no feature: 1-NN fallback (wood)
    targets_->push_back(Point(8.f, 0.99f, {std::nanf(""), 1}));  // 4: NaN feature: fallback (steel)
  }
  GaussianCloud Propagate(PropagationMethod method, double temperature = 0.1) {
    MaterialPropagation propagation;
    propagation.setInputCloud(targets_);
    propagation.setSources(sources_);
    propagation.setMaterials(TwoMaterials());
    propagation.setMethod(method);
    propagation.setTemperature(temperature);
    GaussianCloud out;
    propagation.filter(out);
    stats_ = propagation.getStats();
    return out;
  }
  GaussianCloud::Ptr sources_, targets_;
  PropagationStats stats_;
};

TEST_F(Propagation, ArgmaxFollowsFeaturesKnnFollowsPositions) {
  const GaussianCloud argmax = Propagate(PropagationMethod::kArgmax);
  ASSERT_EQ(argmax.size(), 5u);
  EXPECT_EQ(argmax[0].material, 0u);
  EXPECT_EQ(argmax[1].material, 1u);
  EXPECT_EQ(argmax[2].material, kNoMaterial);
  EXPECT_FLOAT_EQ(argmax[2].mat_prob[0], 0.f);
  EXPECT_FLOAT_EQ(argmax[2].density[0], 0.f);
  EXPECT_EQ(argmax[3].material, 0u);
  EXPECT_EQ(argmax[4].material, 1u);
  EXPECT_FLOAT_EQ(argmax[0].mat_prob[0], 1.f);
  EXPECT_FLOAT_EQ(argmax[0].density[0], 600.f);
  EXPECT_EQ(stats_.targets, 4u);
  EXPECT_EQ(stats_.non_targets, 1u);
  EXPECT_EQ(stats_.knn_fallback_targets, 2u);
  EXPECT_EQ(stats_.sources_used, 2u);
  // Other fields are kept.
  EXPECT_FLOAT_EQ(argmax[0].x, 9.f);
  EXPECT_FLOAT_EQ(argmax[1].feat[1], 0.7f);

  const GaussianCloud knn = Propagate(PropagationMethod::kKnn);
  EXPECT_EQ(knn[0].material, 1u);
  EXPECT_EQ(knn[1].material, 0u);
  EXPECT_EQ(knn[2].material, kNoMaterial);
  EXPECT_EQ(stats_.knn_fallback_targets, 0u);
}

TEST_F(Propagation, SoftmaxClosedFormAndTemperatureLimits) {
  const GaussianCloud soft = Propagate(PropagationMethod::kSoftmax, 0.1);
  // Target 0: logits 0.9 and 0.1 -> P(wood) = 1 / (1 + exp(-8)).
  const double p0 = 1.0 / (1.0 + std::exp(-(0.9 - 0.1) / 0.1));
  EXPECT_NEAR(soft[0].mat_prob[0], p0, 1e-6);
  EXPECT_NEAR(soft[0].mat_prob[1], 1 - p0, 1e-6);
  EXPECT_NEAR(soft[0].density[0], p0 * 600 + (1 - p0) * 7800, 1e-2);
  // A tiny temperature is the argmax; a huge one averages the sources.
  const GaussianCloud cold = Propagate(PropagationMethod::kSoftmax, 1e-6);
  EXPECT_FLOAT_EQ(cold[0].mat_prob[0], 1.f);
  EXPECT_FLOAT_EQ(cold[1].mat_prob[1], 1.f);
  const GaussianCloud hot = Propagate(PropagationMethod::kSoftmax, 1e9);
  EXPECT_NEAR(hot[0].mat_prob[0], 0.5, 1e-6);
  EXPECT_NEAR(hot[1].mat_prob[0], 0.5, 1e-6);
  // Equal probabilities: the lowest index.
  EXPECT_EQ(hot[0].material, 0u);
}

TEST_F(Propagation, LocalSoftmaxRunsOverTheNearestSourcesOnly) {
  // Two more sources near x = 9: steel-labelled, one with a feature like target 0's. The local
  // softmax over the 2 nearest sources of target 0 (x = 9: the sources at 9.5 and 10) never sees
  // the far wood source at 0 that the global softmax and argmax follow.
  sources_->push_back(Source(9.5f, {0.8f, 0.2f}, 0, 1));
  MaterialPropagation propagation;
  propagation.setInputCloud(targets_);
  propagation.setSources(sources_);
  propagation.setMaterials(TwoMaterials());
  propagation.setMethod(PropagationMethod::kLocal);
  propagation.setLocalNeighbours(2);
  GaussianCloud local;
  propagation.filter(local);
  EXPECT_EQ(local[0].material, 1u);
  EXPECT_FLOAT_EQ(local[0].mat_prob[1], 1.f);
  // Target 1 (x = 1): its 2 nearest are the wood source at 0 and the steel one at 9.5; the
  // softmax of its logits (0.2, 0.7 * 0 + 0.2 * 0.8 + ...) decides, in closed form.
  const double wood = 0.2 * 1 + 0.7 * 0, steel = 0.2 * 0.8 + 0.7 * 0.2;
  const double p_wood = 1.0 / (1.0 + std::exp((steel - wood) / 0.1));
  EXPECT_NEAR(local[1].mat_prob[0], p_wood, 1e-6);
  EXPECT_EQ(local[2].material, kNoMaterial);
  EXPECT_EQ(local[3].material, 0u);  // no feature: 1-NN fallback, as the other feature methods
  EXPECT_EQ(propagation.getStats().knn_fallback_targets, 2u);
  // With every source in reach it is the global softmax.
  propagation.setLocalNeighbours(100);
  propagation.filter(local);
  propagation.setMethod(PropagationMethod::kSoftmax);
  GaussianCloud global;
  propagation.filter(global);
  for (std::size_t i = 0; i < local.size(); ++i)
    for (int m = 0; m < 2; ++m) EXPECT_NEAR(local[i].mat_prob[m], global[i].mat_prob[m], 1e-6);
  PropagationMethod parsed;
  ASSERT_TRUE(ParsePropagationMethod("local", &parsed));
  EXPECT_EQ(parsed, PropagationMethod::kLocal);
}

TEST_F(Propagation, BadSourcesAreIgnoredOrRefused) {
  // An unlabelled source is ignored (counted).
  sources_->push_back(Source(9.5f, {0.9f, 0.1f}, 0, 0));
  Propagate(PropagationMethod::kArgmax);
  EXPECT_EQ(stats_.sources_unlabelled, 1u);
  // A labelled source with a NaN or zero feature is ignored by the feature methods only.
  sources_->push_back(Source(9.6f, {std::nanf(""), 0.1f}, 1, 0));
  sources_->push_back(Source(9.7f, {0, 0}, 1, 0));
  const GaussianCloud argmax = Propagate(PropagationMethod::kArgmax);
  EXPECT_EQ(stats_.sources_bad_feature, 2u);
  EXPECT_EQ(stats_.sources_used, 2u);
  EXPECT_EQ(argmax[0].material, 0u);
  Propagate(PropagationMethod::kKnn);
  EXPECT_EQ(stats_.sources_used, 4u);
  // A probability beyond the candidate count: sources and materials.json do not match.
  sources_->push_back(Source(3.f, {1, 0}, 1, 0));
  sources_->back().mat_prob[2] = 0.5f;
  EXPECT_THROW(Propagate(PropagationMethod::kKnn), DataError);
}

TEST_F(Propagation, RefusesWhatCannotGiveAnAnswer) {
  // No labelled source at all.
  for (auto& s : *sources_) s.mat_prob[0] = s.mat_prob[1] = 0.f;
  EXPECT_THROW(Propagate(PropagationMethod::kKnn), DataError);
  SetUp();
  // No source with a feature: the feature methods refuse, knn works.
  for (auto& s : *sources_) std::fill(std::begin(s.feat), std::end(s.feat), 0.f);
  EXPECT_THROW(Propagate(PropagationMethod::kSoftmax), DataError);
  EXPECT_NO_THROW(Propagate(PropagationMethod::kKnn));
  SetUp();
  // No target with a feature.
  for (auto& t : *targets_) std::fill(std::begin(t.feat), std::end(t.feat), std::nanf(""));
  EXPECT_THROW(Propagate(PropagationMethod::kArgmax), DataError);
  SetUp();
  // No target above the opacity threshold.
  for (auto& t : *targets_) t.opacity = Logit(0.5f);
  EXPECT_THROW(Propagate(PropagationMethod::kKnn), DataError);
  SetUp();
  // Options and materials.
  EXPECT_THROW(Propagate(PropagationMethod::kSoftmax, 0.0), OptionError);
  EXPECT_THROW(Propagate(PropagationMethod::kSoftmax, kInf), OptionError);
  MaterialPropagation propagation;
  propagation.setInputCloud(targets_);
  propagation.setSources(sources_);
  GaussianCloud out;
  EXPECT_THROW(propagation.filter(out), DataError);  // zero candidates
  propagation.setMaterials(std::vector<vlm::Material>(9, TwoMaterials()[0]));
  EXPECT_THROW(propagation.filter(out), DataError);  // more than 8
  MaterialPropagation no_sources;
  no_sources.setInputCloud(targets_);
  no_sources.setMaterials(TwoMaterials());
  EXPECT_THROW(no_sources.filter(out), OptionError);
}

// Two parts on a line (wood x < 0, steel x > 0, one region feature each), sources every 0.1 with
// 30 % of their labels wrong, as a CLIP run's may be: k-NN copies the nearest source's mistake,
// the feature softmax averages a whole region's sources and outvotes it (docs/filters.md,
// "label noise").
TEST(PropagationNoise, RegionSoftmaxOutvotesWrongSourceLabelsThatKnnCopies) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  GaussianCloud::Ptr sources(new GaussianCloud), targets(new GaussianCloud);
  int wrong = 0;
  for (int i = -50; i < 50; ++i) {
    const float x = 0.1f * float(i) + 0.05f;
    const bool steel = x > 0, flip = unit(rng) < 0.3;
    wrong += flip;
    const bool label = steel != flip;
    sources->push_back(
        Source(x, {steel ? 0.f : 1.f, steel ? 1.f : 0.f}, label ? 0.f : 1.f, label ? 1.f : 0.f));
  }
  for (int i = -200; i < 200; ++i) {
    const float x = 0.025f * float(i) + 0.0125f;
    targets->push_back(Point(x, 0.99f, {x > 0 ? 0.f : 1.f, x > 0 ? 1.f : 0.f}));
  }
  ASSERT_GT(wrong, 20);
  auto accuracy = [&](PropagationMethod method) {
    MaterialPropagation propagation;
    propagation.setInputCloud(targets);
    propagation.setSources(sources);
    propagation.setMaterials(TwoMaterials());
    propagation.setMethod(method);
    GaussianCloud out;
    propagation.filter(out);
    int right = 0;
    for (const auto& p : out) right += p.material == (p.x > 0 ? 1u : 0u);
    return double(right) / double(out.size());
  };
  const double knn = accuracy(PropagationMethod::kKnn);
  EXPECT_NEAR(knn, 1.0 - double(wrong) / 100.0, 0.05);  // each wrong source owns its cell
  EXPECT_EQ(accuracy(PropagationMethod::kSoftmax), 1.0);
  // The paper's argmax takes the single most similar source: with identical features within a
  // part, the first source of the part (ties keep the lowest index), right or wrong.
  const double first_wood_right = (*sources)[0].mat_prob[0] > 0.5f ? 0.5 : 0.0;
  const double first_steel_right = (*sources)[50].mat_prob[1] > 0.5f ? 0.5 : 0.0;
  EXPECT_EQ(accuracy(PropagationMethod::kArgmax), first_wood_right + first_steel_right);
}

TEST(PropagationReference, BlockedSoftmaxMatchesBruteForce) {
  // 700 targets (three blocks), 50 sources, 3 materials, random features and probabilities.
  std::mt19937 rng(11);
  std::normal_distribution<float> n(0.f, 0.3f);
  std::uniform_real_distribution<float> u(0.f, 1.f);
  GaussianCloud::Ptr sources(new GaussianCloud), targets(new GaussianCloud);
  auto random_point = [&](float opacity) {
    GaussianPoint p;
    p.x = n(rng);
    p.y = n(rng);
    p.z = n(rng);
    p.opacity = Logit(opacity);
    for (float& f : p.feat) f = n(rng);
    return p;
  };
  for (int s = 0; s < 50; ++s) {
    GaussianPoint p = random_point(0.99f);
    for (int i = 0; i < 3; ++i) p.mat_prob[i] = u(rng);
    sources->push_back(p);
  }
  for (int t = 0; t < 700; ++t) targets->push_back(random_point(0.97f));
  auto materials = TwoMaterials();
  vlm::Material rubber;
  rubber.name = "rubber";
  rubber.density_kg_m3 = {900, 1300};
  materials.push_back(rubber);
  for (const auto method : {PropagationMethod::kSoftmax, PropagationMethod::kArgmax}) {
    MaterialPropagation propagation;
    propagation.setInputCloud(targets);
    propagation.setSources(sources);
    propagation.setMaterials(materials);
    propagation.setMethod(method);
    propagation.setTemperature(0.25);
    GaussianCloud out;
    propagation.filter(out);
    double worst = 0;
    for (std::size_t t = 0; t < targets->size(); ++t) {
      std::vector<double> logits;
      for (const auto& s : *sources) {
        double dot = 0;
        for (int d = 0; d < kFeatureDim; ++d) dot += double((*targets)[t].feat[d]) * s.feat[d];
        logits.push_back(dot);
      }
      std::vector<double> w;
      if (method == PropagationMethod::kSoftmax) {
        w = Softmax(logits, 0.25);
      } else {
        w.assign(logits.size(), 0.0);
        w[std::max_element(logits.begin(), logits.end()) - logits.begin()] = 1.0;
      }
      double expected[3] = {0, 0, 0};
      for (std::size_t s = 0; s < sources->size(); ++s) {
        const auto& src = (*sources)[s];
        const double sum = double(src.mat_prob[0]) + src.mat_prob[1] + src.mat_prob[2];
        for (int i = 0; i < 3; ++i) expected[i] += w[s] * src.mat_prob[i] / sum;
      }
      for (int i = 0; i < 3; ++i) worst = std::max(worst, std::abs(expected[i] - out[t].mat_prob[i]));
    }
    EXPECT_LT(worst, 1e-4) << PropagationMethodName(method);
  }
}

}  // namespace
}  // namespace pugs::filters
