#include "pugs/core/conventions.h"

#include <Eigen/SVD>

#include <cmath>

namespace pugs {

Eigen::Matrix3d CvFromGlCamera() { return Eigen::Vector3d(1.0, -1.0, -1.0).asDiagonal(); }

Eigen::Matrix3d PclFrustumFromCvCamera() {
  // PCL frustum axes expressed in OpenCV camera axes: X_pcl = +Z_cv (forward),
  // Y_pcl = -Y_cv (up), Z_pcl = +X_cv (right).
  Eigen::Matrix3d pcl_from_cv;
  pcl_from_cv << 0, 0, 1,   //
      0, -1, 0,             //
      1, 0, 0;
  return pcl_from_cv;
}

Rigid3d CamFromWorldFromGlCamToWorld(const Eigen::Matrix4d& world_from_cam_gl) {
  Eigen::Matrix3d rotation = world_from_cam_gl.topLeftCorner<3, 3>();
  // Orthonormalise (transforms.json often carries float noise) via the closest rotation.
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(rotation, Eigen::ComputeFullU | Eigen::ComputeFullV);
  rotation = svd.matrixU() * svd.matrixV().transpose();
  Rigid3d world_from_cam_cv = Rigid3d::Identity();
  world_from_cam_cv.linear() = rotation * CvFromGlCamera();
  world_from_cam_cv.translation() = world_from_cam_gl.topRightCorner<3, 1>();
  return world_from_cam_cv.inverse();
}

Eigen::Matrix4d GlCamToWorldFromCamFromWorld(const Rigid3d& cam_from_world) {
  const Rigid3d world_from_cam_cv = cam_from_world.inverse();
  Eigen::Matrix4d world_from_cam_gl = Eigen::Matrix4d::Identity();
  world_from_cam_gl.topLeftCorner<3, 3>() = world_from_cam_cv.linear() * CvFromGlCamera();
  world_from_cam_gl.topRightCorner<3, 1>() = world_from_cam_cv.translation();
  return world_from_cam_gl;
}

Rigid3d CamFromWorldFromColmap(const Eigen::Vector4d& qvec_wxyz, const Eigen::Vector3d& tvec) {
  Eigen::Quaterniond q(qvec_wxyz[0], qvec_wxyz[1], qvec_wxyz[2], qvec_wxyz[3]);
  q.normalize();
  Rigid3d cam_from_world = Rigid3d::Identity();
  cam_from_world.linear() = q.toRotationMatrix();
  cam_from_world.translation() = tvec;
  return cam_from_world;
}

void ColmapFromCamFromWorld(const Rigid3d& cam_from_world, Eigen::Vector4d* qvec_wxyz,
                            Eigen::Vector3d* tvec) {
  Eigen::Quaterniond q(cam_from_world.rotation());
  if (q.w() < 0) q.coeffs() *= -1.0;
  *qvec_wxyz = {q.w(), q.x(), q.y(), q.z()};
  *tvec = cam_from_world.translation();
}

Eigen::Matrix4f PclFrustumCullingPose(const Rigid3d& cam_from_world) {
  // FrustumCulling wants world_from_cam with the camera expressed in its own axes:
  // world_from_cam_pcl = world_from_cam_cv * cv_from_pcl.
  const Rigid3d world_from_cam_cv = cam_from_world.inverse();
  Eigen::Matrix4d pose = Eigen::Matrix4d::Identity();
  pose.topLeftCorner<3, 3>() = world_from_cam_cv.linear() * PclFrustumFromCvCamera().transpose();
  pose.topRightCorner<3, 1>() = world_from_cam_cv.translation();
  return pose.cast<float>();
}

Eigen::Vector3d CameraCentre(const Rigid3d& cam_from_world) {
  return cam_from_world.inverse().translation();
}

double FocalFromFieldOfView(double fov_radians, double image_size_px) {
  return 0.5 * image_size_px / std::tan(0.5 * fov_radians);
}

}  // namespace pugs
