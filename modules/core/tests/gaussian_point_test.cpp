#include "pugs/core/gaussian_point.h"

#include <gtest/gtest.h>
#include <pcl/common/io.h>

#include <random>

namespace pugs {
namespace {

TEST(GaussianPoint, HasEighteenRegisteredFieldsWithExpectedCounts) {
  std::vector<pcl::PCLPointField> fields;
  pcl::getFields<GaussianPoint>(fields);
  ASSERT_EQ(fields.size(), 18u);  // PCL allows at most 20
  std::map<std::string, int> count;
  for (const auto& f : fields) count[f.name] = static_cast<int>(f.count);
  EXPECT_EQ(count["f_dc"], 3);
  EXPECT_EQ(count["f_rest"], 45);
  EXPECT_EQ(count["scale"], 3);
  EXPECT_EQ(count["rot"], 4);
  EXPECT_EQ(count["feat"], kFeatureDim);
  EXPECT_EQ(count["mat_prob"], kMaxMaterials);
  EXPECT_EQ(count["density"], 2);
  EXPECT_EQ(count["material"], 1);
  EXPECT_EQ(alignof(GaussianPoint), 16u);
}

TEST(GaussianPoint, DefaultIsIdentityUnitScaleHalfOpacityNoMaterial) {
  GaussianPoint p;
  EXPECT_FLOAT_EQ(ActivatedOpacity(p), 0.5f);
  EXPECT_TRUE(ActivatedScales(p).isApprox(Eigen::Vector3f::Ones()));
  EXPECT_TRUE(UnitRotation(p).isApprox(Eigen::Quaternionf::Identity()));
  EXPECT_EQ(p.material, kNoMaterial);
  EXPECT_TRUE(IsFinite(p));
}

TEST(GaussianPoint, SetActivatedRoundTripsThroughStorage) {
  GaussianPoint p;
  const Eigen::Quaternionf q(Eigen::AngleAxisf(0.7f, Eigen::Vector3f(1, 2, 3).normalized()));
  SetActivated(p, 0.9f, Eigen::Vector3f(0.1f, 0.02f, 0.3f), q);
  EXPECT_NEAR(ActivatedOpacity(p), 0.9f, 1e-6);
  EXPECT_TRUE(ActivatedScales(p).isApprox(Eigen::Vector3f(0.1f, 0.02f, 0.3f), 1e-6f));
  EXPECT_TRUE(UnitRotation(p).isApprox(q, 1e-6f));
  SetDcColour(p, Eigen::Vector3f(0.2f, 0.5f, 1.0f));
  EXPECT_TRUE(DcColour(p).isApprox(Eigen::Vector3f(0.2f, 0.5f, 1.0f), 1e-6f));
}

TEST(GaussianPoint, CovarianceMatchesExplicitProductAndUnnormalisedQuaternion) {
  GaussianPoint p;
  p.rot[0] = 2.0f;  // unnormalised quaternion: only the direction matters
  p.rot[1] = 0.4f;
  p.rot[2] = -0.6f;
  p.rot[3] = 1.0f;
  p.scale[0] = std::log(0.5f);
  p.scale[1] = std::log(0.1f);
  p.scale[2] = std::log(2.0f);
  const Eigen::Matrix3f cov = Covariance(p);
  // Slow reference: sum_i s_i^2 r_i r_i^T over the columns r_i of R.
  const Eigen::Matrix3d r =
      Eigen::Quaterniond(2.0, 0.4, -0.6, 1.0).normalized().toRotationMatrix();
  const double s[3] = {0.5, 0.1, 2.0};
  Eigen::Matrix3d expected = Eigen::Matrix3d::Zero();
  for (int i = 0; i < 3; ++i) expected += s[i] * s[i] * r.col(i) * r.col(i).transpose();
  EXPECT_TRUE(cov.cast<double>().isApprox(expected, 1e-5));
  EXPECT_TRUE(cov.isApprox(cov.transpose()));
}

TEST(GaussianPoint, UsedShDegreeFindsHighestNonZeroBand) {
  GaussianCloud cloud;
  cloud.resize(3);
  EXPECT_EQ(UsedShDegree(cloud), 0);
  cloud[1].f_rest[0 * 15 + 2] = 0.1f;  // coefficient 3: degree 1
  EXPECT_EQ(UsedShDegree(cloud), 1);
  cloud[2].f_rest[2 * 15 + 7] = 0.1f;  // coefficient 8: degree 2, blue channel
  EXPECT_EQ(UsedShDegree(cloud), 2);
  cloud[0].f_rest[1 * 15 + 14] = -0.1f;  // coefficient 15: degree 3
  EXPECT_EQ(UsedShDegree(cloud), 3);
}

TEST(GaussianPoint, IsFiniteRejectsNaNAndInf) {
  GaussianPoint p;
  p.y = std::numeric_limits<float>::quiet_NaN();
  EXPECT_FALSE(IsFinite(p));
  p.y = 0;
  p.scale[2] = std::numeric_limits<float>::infinity();
  EXPECT_FALSE(IsFinite(p));
}

}  // namespace
}  // namespace pugs
