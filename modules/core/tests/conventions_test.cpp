#include "pugs/core/conventions.h"

#include <gtest/gtest.h>
#include <pcl/filters/frustum_culling.h>
#include <pcl/point_types.h>

#include <cmath>
#include <random>

namespace pugs {
namespace {

constexpr double kFx = 300.0, kFy = 300.0, kCx = 160.0, kCy = 120.0;
constexpr int kWidth = 320, kHeight = 240;

Rigid3d RandomCamFromWorld(std::mt19937& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::Quaterniond q(n(rng), n(rng), n(rng), n(rng));
  q.normalize();
  Rigid3d cam_from_world = Rigid3d::Identity();
  cam_from_world.linear() = q.toRotationMatrix();
  cam_from_world.translation() = Eigen::Vector3d(n(rng), n(rng), 4.0 + n(rng));
  return cam_from_world;
}

TEST(Conventions, GlCameraToWorldRoundTrip) {
  std::mt19937 rng(1);
  for (int trial = 0; trial < 20; ++trial) {
    const Rigid3d cam_from_world = RandomCamFromWorld(rng);
    const Eigen::Matrix4d world_from_cam_gl = GlCamToWorldFromCamFromWorld(cam_from_world);
    const Rigid3d back = CamFromWorldFromGlCamToWorld(world_from_cam_gl);
    EXPECT_TRUE(back.matrix().isApprox(cam_from_world.matrix(), 1e-12));
  }
}

TEST(Conventions, GlAndCvProjectionsLandOnTheSamePixel) {
  std::mt19937 rng(2);
  const Rigid3d cam_from_world = RandomCamFromWorld(rng);
  const Eigen::Matrix4d world_from_cam_gl = GlCamToWorldFromCamFromWorld(cam_from_world);
  const Eigen::Matrix4d cam_gl_from_world = world_from_cam_gl.inverse();
  for (int i = 0; i < 50; ++i) {
    const Eigen::Vector3d p_world = cam_from_world.inverse() * Eigen::Vector3d(i * 0.01 - 0.2, 0.1, 3.0);
    const Eigen::Vector2d uv = ProjectPinhole(cam_from_world * p_world, kFx, kFy, kCx, kCy);
    // OpenGL camera: looks down -Z, Y up.
    const Eigen::Vector4d g = cam_gl_from_world * p_world.homogeneous();
    const Eigen::Vector2d uv_gl(kFx * g.x() / -g.z() + kCx, -kFy * g.y() / -g.z() + kCy);
    EXPECT_NEAR((uv - uv_gl).norm(), 0.0, 1e-9);
  }
}

TEST(Conventions, CameraLookingDownGlMinusZIsOpenCvPlusZ) {
  // An identity camera-to-world in OpenGL axes looks down world -Z, with world +Y up in the
  // image (so v decreases when y grows).
  const Rigid3d cam_from_world = CamFromWorldFromGlCamToWorld(Eigen::Matrix4d::Identity());
  const Eigen::Vector3d in_cam = cam_from_world * Eigen::Vector3d(0.0, 1.0, -5.0);
  EXPECT_GT(in_cam.z(), 0.0);
  EXPECT_LT(ProjectPinhole(in_cam, kFx, kFy, kCx, kCy).y(), kCy);
  EXPECT_TRUE(CameraCentre(cam_from_world).isZero(1e-12));
}

TEST(Conventions, ColmapQuaternionRoundTripAndKnownValue) {
  std::mt19937 rng(3);
  for (int trial = 0; trial < 20; ++trial) {
    const Rigid3d cam_from_world = RandomCamFromWorld(rng);
    Eigen::Vector4d q;
    Eigen::Vector3d t;
    ColmapFromCamFromWorld(cam_from_world, &q, &t);
    EXPECT_GE(q[0], 0.0);
    EXPECT_TRUE(CamFromWorldFromColmap(q, t).matrix().isApprox(cam_from_world.matrix(), 1e-12));
  }
  // 90 degrees about +Z: q = (cos 45, 0, 0, sin 45), maps x to y (Hamilton, as COLMAP).
  const Rigid3d r = CamFromWorldFromColmap(Eigen::Vector4d(std::sqrt(0.5), 0, 0, std::sqrt(0.5)),
                                           Eigen::Vector3d::Zero());
  EXPECT_TRUE((r * Eigen::Vector3d::UnitX()).isApprox(Eigen::Vector3d::UnitY(), 1e-12));
}

TEST(Conventions, PclFrustumCullingSeesWhatThePinholeSees) {
  std::mt19937 rng(4);
  const Rigid3d cam_from_world = RandomCamFromWorld(rng);
  auto cloud = std::make_shared<pcl::PointCloud<pcl::PointXYZ>>();
  std::uniform_real_distribution<double> u(-0.3, 1.3), depth(0.5, 8.0);
  std::vector<bool> inside;
  for (int i = 0; i < 3000; ++i) {
    // Sample in image space (with margin) so both inside and outside occur.
    const double px = u(rng) * kWidth, py = u(rng) * kHeight, z = depth(rng);
    const Eigen::Vector3d p_cam((px - kCx) / kFx * z, (py - kCy) / kFy * z, z);
    const Eigen::Vector3d p_world = cam_from_world.inverse() * p_cam;
    const Eigen::Vector2d uv = ProjectPinhole(cam_from_world * p_world, kFx, kFy, kCx, kCy);
    const double margin = 0.5;  // avoid float ties at the frustum planes
    if (std::abs(uv.x()) < margin || std::abs(uv.x() - kWidth) < margin ||
        std::abs(uv.y()) < margin || std::abs(uv.y() - kHeight) < margin || std::abs(z - 1.0) < 1e-3 ||
        std::abs(z - 7.0) < 1e-3)
      continue;
    cloud->emplace_back(p_world.x(), p_world.y(), p_world.z());
    inside.push_back(uv.x() >= 0 && uv.x() <= kWidth && uv.y() >= 0 && uv.y() <= kHeight &&
                     z >= 1.0 && z <= 7.0);
  }
  pcl::FrustumCulling<pcl::PointXYZ> culling;
  culling.setInputCloud(cloud);
  culling.setCameraPose(PclFrustumCullingPose(cam_from_world));
  culling.setHorizontalFOV(static_cast<float>(2.0 * std::atan(0.5 * kWidth / kFx) * 180.0 / M_PI));
  culling.setVerticalFOV(static_cast<float>(2.0 * std::atan(0.5 * kHeight / kFy) * 180.0 / M_PI));
  culling.setNearPlaneDistance(1.0f);
  culling.setFarPlaneDistance(7.0f);
  pcl::Indices kept;
  culling.filter(kept);
  std::vector<bool> kept_mask(cloud->size(), false);
  for (int index : kept) kept_mask[index] = true;
  int disagreements = 0, inside_count = 0;
  for (std::size_t i = 0; i < cloud->size(); ++i) {
    disagreements += kept_mask[i] != inside[i];
    inside_count += inside[i];
  }
  EXPECT_GT(inside_count, 500);
  EXPECT_EQ(disagreements, 0);
}

TEST(Conventions, FocalFromBlenderFieldOfView) {
  // NeRF-synthetic lego: camera_angle_x 0.6911112070083618 at 800 px -> 1111.11 px.
  EXPECT_NEAR(FocalFromFieldOfView(0.6911112070083618, 800.0), 1111.111, 1e-3);
}

}  // namespace
}  // namespace pugs
