// The grasp rule, case by case, with the numbers worked out by hand.
#include <gtest/gtest.h>

#include "pugs/volume/grasp.h"
#include "pugs/volume/gaussian_integration.h"
#include "pugs/core/error.h"
#include "test_clouds.h"

namespace pugs::volume {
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

TEST(Grasp, PropertiesFromARotatedBoxOfGaussians) {
  // A 60 x 100 x 200 mm box, rotated: the jaws close along its 60 mm side. Young's modulus
  // 8-12 GPa on three quarters of the volume (by the x < 0.05 half-space of the unrotated
  // box), none on the rest; friction 0.3-0.5 everywhere.
  GaussianCloud cloud = test::SolidBox({0.06, 0.1, 0.2}, 0.004);
  const Eigen::Matrix3d rotation =
      (Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()) * Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()))
          .toRotationMatrix();
  double known = 0, total = 0;
  for (GaussianPoint& p : cloud) {
    const Eigen::Vector3d x = rotation * Eigen::Vector3d(p.x, p.y, p.z);
    const bool has_young = p.z < 0.05;
    const double w = GaussianVolumeWeight(p);
    total += w;
    if (has_young) {
      known += w;
      p.young[0] = 8, p.young[1] = 12;
    }
    p.friction[0] = 0.3f, p.friction[1] = 0.5f;
    p.x = static_cast<float>(x.x()), p.y = static_cast<float>(x.y()), p.z = static_cast<float>(x.z());
  }
  const GraspProperties g = GraspPropertiesFromCloud(cloud, "box", 2.0);
  EXPECT_EQ(g.gaussians, cloud.size());
  EXPECT_NEAR(std::abs(g.grasp_axis.dot(rotation.col(0))), 1.0, 1e-6);  // the 60 mm side
  EXPECT_NEAR(g.width_m, 0.06, 1e-4);  // centres 0.06 - 2 x 2 sigma apart, + 2 x 2 sigma
  ASSERT_TRUE(g.young_gpa);
  EXPECT_NEAR(g.young_gpa->first, 8.0, 1e-4);
  EXPECT_NEAR(g.young_gpa->second, 12.0, 1e-4);
  EXPECT_NEAR(g.young_known_fraction, known / total, 1e-9);
  EXPECT_LT(g.young_known_fraction, 0.95);
  ASSERT_TRUE(g.friction);
  EXPECT_NEAR(g.friction->first, 0.3, 1e-6);
  EXPECT_NEAR(g.friction_known_fraction, 1.0, 1e-12);
  // No physics fields: no modulus; too few Gaussians: an error naming the input.
  GaussianCloud plain = test::SolidBox({0.06, 0.1, 0.2}, 0.004);
  EXPECT_FALSE(GraspPropertiesFromCloud(plain).young_gpa);
  plain.resize(3);
  try {
    GraspPropertiesFromCloud(plain, "three.pcd");
    FAIL() << "no error";
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("three.pcd"), std::string::npos);
  }
}

}  // namespace
}  // namespace pugs::volume
