/// \file conventions.h
/// \brief Every axis and pixel convention pugs meets, in one tested place.
///
/// Internal convention (the COLMAP/OpenCV one): camera axes X right, Y down, Z forward;
/// poses are rigid transforms named by direction, `cam_from_world` maps world points into the
/// camera frame; pixel (i, j) has its centre at continuous image coordinates (i + 0.5, j + 0.5),
/// and a camera point (x, y, z) projects to u = fx x/z + cx, v = fy y/z + cy.
///
/// Other conventions met at the edges:
/// - OpenGL / Blender / NeRF / nerfstudio cameras: X right, Y up, Z backward (looks down -Z);
///   transforms.json stores `world_from_cam_gl` (camera-to-world) 4x4 matrices.
/// - PCL's FrustumCulling: X forward, Y up, Z right, pose = world_from_cam in those axes.
/// - COLMAP images.bin/txt: the cam_from_world rotation as a Hamilton quaternion (w,x,y,z)
///   and translation, i.e. exactly our internal convention.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace pugs {

/// \brief Rigid transform with its direction in the name of every variable holding one.
using Rigid3d = Eigen::Isometry3d;

/// \brief Rotation that maps OpenGL camera axes to OpenCV camera axes (and back: it is its own
/// inverse): diag(1, -1, -1).
Eigen::Matrix3d CvFromGlCamera();

/// \brief Rotation mapping OpenCV camera axes to PCL FrustumCulling camera axes
/// (X forward, Y up, Z right).
Eigen::Matrix3d PclFrustumFromCvCamera();

/// \brief cam_from_world (OpenCV axes) from a transforms.json camera-to-world matrix in
/// OpenGL axes. The rotation is orthonormalised (transforms.json carries float noise); callers
/// reject matrices that are not rigid before calling this.
Rigid3d CamFromWorldFromGlCamToWorld(const Eigen::Matrix4d& world_from_cam_gl);

/// \brief The transforms.json camera-to-world matrix (OpenGL axes) for a cam_from_world pose.
Eigen::Matrix4d GlCamToWorldFromCamFromWorld(const Rigid3d& cam_from_world);

/// \brief cam_from_world from a COLMAP pose (qvec w,x,y,z and tvec of cam_from_world).
Rigid3d CamFromWorldFromColmap(const Eigen::Vector4d& qvec_wxyz, const Eigen::Vector3d& tvec);

/// \brief COLMAP qvec (w,x,y,z, w >= 0) and tvec of a cam_from_world pose.
void ColmapFromCamFromWorld(const Rigid3d& cam_from_world, Eigen::Vector4d* qvec_wxyz,
                            Eigen::Vector3d* tvec);

/// \brief The camera pose PCL's FrustumCulling::setCameraPose expects (world_from_cam in its
/// X-forward/Y-up/Z-right axes), from our cam_from_world.
Eigen::Matrix4f PclFrustumCullingPose(const Rigid3d& cam_from_world);

/// \brief Camera centre in world coordinates.
Eigen::Vector3d CameraCentre(const Rigid3d& cam_from_world);

/// \brief Pinhole projection of a camera-frame point to continuous pixel coordinates.
inline Eigen::Vector2d ProjectPinhole(const Eigen::Vector3d& point_in_cam, double fx, double fy,
                                      double cx, double cy) {
  return {fx * point_in_cam.x() / point_in_cam.z() + cx,
          fy * point_in_cam.y() / point_in_cam.z() + cy};
}

/// \brief Focal length in pixels from a horizontal field of view (Blender `camera_angle_x`).
double FocalFromFieldOfView(double fov_radians, double image_size_px);

}  // namespace pugs
