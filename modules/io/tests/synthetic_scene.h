// A synthetic scene generated in code (as COLMAP's SynthesizeDataset): cameras on a sphere
// looking at the origin, random 3D points, optional tiny images on disk.
#pragma once

#include <opencv2/imgcodecs.hpp>

#include <random>

#include "pugs/io/scene.h"

namespace pugs::io::testing {

inline Rigid3d LookAt(const Eigen::Vector3d& centre, const Eigen::Vector3d& target, const Eigen::Vector3d& up) {
  const Eigen::Vector3d forward = (target - centre).normalized();  // +Z of an OpenCV camera
  const Eigen::Vector3d right = forward.cross(up).normalized();   // +X
  const Eigen::Vector3d down = forward.cross(right);              // +Y
  Eigen::Matrix3d world_from_cam;
  world_from_cam.col(0) = right;
  world_from_cam.col(1) = down;
  world_from_cam.col(2) = forward;
  Rigid3d cam_from_world = Rigid3d::Identity();
  cam_from_world.linear() = world_from_cam.transpose();
  cam_from_world.translation() = -world_from_cam.transpose() * centre;
  return cam_from_world;
}

/// `views` cameras at radius 4 around the origin; images written to `image_folder` if set.
inline Scene SyntheticScene(int views, const std::filesystem::path& image_folder = {}, int width = 64,
                            int height = 48, unsigned seed = 7) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Scene scene;
  for (int i = 0; i < views; ++i) {
    const double azimuth = 2 * M_PI * i / views, elevation = 0.3 + 0.4 * std::sin(i);
    const Eigen::Vector3d centre(4 * std::cos(elevation) * std::cos(azimuth),
                                 4 * std::cos(elevation) * std::sin(azimuth), 4 * std::sin(elevation));
    View view;
    view.name = "view_" + std::to_string(100 + i) + ".png";
    view.camera = Camera::Pinhole(width, height, 50.0 + i, 50.0 + i, width / 2.0 + 0.25 * i, height / 2.0 - 0.5);
    view.cam_from_world = LookAt(centre, Eigen::Vector3d(0.1 * u(rng), 0.1 * u(rng), 0.0), Eigen::Vector3d::UnitZ());
    if (!image_folder.empty()) {
      std::filesystem::create_directories(image_folder);
      view.image_path = image_folder / view.name;
      cv::Mat rgba(height, width, CV_8UC4, cv::Scalar(10 * i, 20, 30, 255));
      cv::imwrite(view.image_path.string(), rgba);
    }
    scene.views.push_back(view);
  }
  for (int i = 0; i < 40; ++i) {
    ScenePoint p;
    p.xyz = Eigen::Vector3d(u(rng), u(rng), u(rng)) * 0.8;
    p.rgb = Eigen::Vector3f(i / 40.0f, 0.5f, 1.0f);
    scene.points.push_back(p);
  }
  return scene;
}

}  // namespace pugs::io::testing
