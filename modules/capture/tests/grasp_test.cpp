// The grasp rule, case by case, with the numbers worked out by hand.
#include <gtest/gtest.h>

#include "pugs/capture/grasp.h"
#include "pugs/core/error.h"

namespace pugs::capture {
namespace {

TEST(Grasp, CeramicMugIsRigidAndEasyToHold) {
  // Ceramic 50-120 GPa (midpoint 77 GPa): rigid. 0.35 kg, friction 0.4-0.6, 82 mm wide.
  const GraspSuggestion s = SuggestGrasp({{50, 120}, std::make_pair(0.4, 0.6), {0.3, 0.35}, 0.082});
  EXPECT_EQ(s.stiffness_class, "rigid");
  EXPECT_TRUE(s.fits);
  EXPECT_NEAR(s.opening_m, 0.085, 1e-12);  // 0.102 capped at the stroke
  EXPECT_NEAR(s.force_min_n, 2.0 * 0.35 * 9.81 / (2 * 0.4), 1e-12);  // 8.58 N
  EXPECT_NEAR(s.force_max_n, 100.0, 1e-12);
  EXPECT_TRUE(s.safe);
  EXPECT_TRUE(s.note.empty());
}

TEST(Grasp, ClassesFollowTheMidpoint) {
  auto cls = [](double lo, double hi) { return SuggestGrasp({{lo, hi}, std::nullopt, {0.1, 0.1}, 0.05}).stiffness_class; };
  EXPECT_EQ(cls(0.001, 0.005), "very soft");  // foam
  EXPECT_EQ(cls(0.01, 0.1), "soft");          // rubber
  EXPECT_EQ(cls(1, 3), "medium");             // plastic
  EXPECT_EQ(cls(8, 14), "stiff");             // wood
  EXPECT_EQ(cls(190, 210), "rigid");          // steel
  EXPECT_EQ(cls(0.001, 1.0), "soft");         // sqrt(0.001) = 0.032: the midpoint, not the ends
}

TEST(Grasp, DefaultFrictionUnsafeAndTooWide) {
  // Soft foam block, 1.2 kg, no friction predicted: F_min = 2 x 1.2 x 9.81 / 0.6 = 39.2 N > 2 N.
  GraspSuggestion s = SuggestGrasp({{0.001, 0.002}, std::nullopt, {1.0, 1.2}, 0.05});
  EXPECT_NEAR(s.friction_used, 0.3, 1e-12);
  EXPECT_NEAR(s.force_min_n, 2 * 1.2 * 9.81 / 0.6, 1e-9);
  EXPECT_NEAR(s.force_max_n, 2.0, 1e-12);
  EXPECT_FALSE(s.safe);
  EXPECT_NE(s.note.find("more than the 2.0 N"), std::string::npos) << s.note;
  EXPECT_NEAR(s.opening_m, 0.07, 1e-12);
  s = SuggestGrasp({{1, 2}, std::nullopt, {0.1, 0.1}, 0.12});
  EXPECT_FALSE(s.fits);
  EXPECT_FALSE(s.safe);
  EXPECT_NE(s.note.find("does not fit"), std::string::npos);
  GraspOptions strong;
  strong.max_force_n = 20;
  EXPECT_NEAR(SuggestGrasp({{100, 200}, std::nullopt, {0.1, 0.1}, 0.05}, strong).force_max_n, 20.0, 1e-12);
  EXPECT_THROW(SuggestGrasp({{0, 1}, std::nullopt, {0.1, 0.1}, 0.05}), OptionError);
  EXPECT_THROW(SuggestGrasp({{1, 2}, std::nullopt, {0.1, 0.1}, 0.0}), OptionError);
  EXPECT_NE(GraspRuleText().find("F = s m g / (2 mu)"), std::string::npos);
}

}  // namespace
}  // namespace pugs::capture
