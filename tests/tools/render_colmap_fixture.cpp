// Renders the COLMAP fixture shipped in tests/data/colmap_cube: a cube with a solid
// value-noise texture on a textured ground plane, seen by 14 cameras on a half orbit, ray-cast
// exactly (no antialiasing artefacts that would bias SIFT). Also writes the true poses as
// transforms.json (nerfstudio form). Run once; the output is committed.
//   render_colmap_fixture OUT_DIR
#include <opencv2/imgcodecs.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <random>

#include "value_noise.h"
#include "pugs/core/conventions.h"

namespace {

constexpr int kWidth = 480, kHeight = 360, kViews = 14;
constexpr double kFocal = 420.0;

using pugs::testing::ValueNoise;

cv::Vec3b Texture(const Eigen::Vector3d& p, bool ground) {
  double v = 0, amplitude = 0.5, frequency = ground ? 6.0 : 9.0;
  for (int octave = 0; octave < 4; ++octave, amplitude *= 0.5, frequency *= 2.1) v += amplitude * ValueNoise(p * frequency);
  const double c = std::clamp(v, 0.0, 1.0) * 255;
  return ground ? cv::Vec3b(c * 0.6, c * 0.8, c) : cv::Vec3b(c, c * 0.7, c * 0.4);
}

// Ray against the unit cube [-0.5, 0.5]^2 x [0, 1] and the plane z = 0.
bool Trace(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, cv::Vec3b* colour) {
  double t_near = -1e9, t_far = 1e9;
  const Eigen::Vector3d lo(-0.5, -0.5, 0.0), hi(0.5, 0.5, 1.0);
  for (int a = 0; a < 3; ++a) {
    const double t1 = (lo[a] - origin[a]) / dir[a], t2 = (hi[a] - origin[a]) / dir[a];
    t_near = std::max(t_near, std::min(t1, t2));
    t_far = std::min(t_far, std::max(t1, t2));
  }
  if (t_near <= t_far && t_near > 0) {
    *colour = Texture(origin + t_near * dir, false);
    return true;
  }
  if (dir.z() < 0) {
    const double t = -origin.z() / dir.z();
    const Eigen::Vector3d hit = origin + t * dir;
    if (hit.head<2>().norm() < 6) {
      *colour = Texture(hit, true);
      return true;
    }
  }
  *colour = cv::Vec3b(200, 180, 160);
  return false;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::cerr << "usage: render_colmap_fixture OUT_DIR\n";
    return 2;
  }
  const std::filesystem::path out(argv[1]);
  std::filesystem::create_directories(out / "images");
  std::ofstream json(out / "transforms.json");
  json.precision(17);
  json << "{\n  \"fl_x\": " << kFocal << ", \"fl_y\": " << kFocal << ", \"cx\": " << kWidth / 2.0 << ", \"cy\": "
       << kHeight / 2.0 << ", \"w\": " << kWidth << ", \"h\": " << kHeight << ",\n  \"frames\": [\n";
  for (int i = 0; i < kViews; ++i) {
    const double azimuth = M_PI * i / kViews;  // a half orbit, 13 degrees apart
    const Eigen::Vector3d centre(3.2 * std::cos(azimuth), 3.2 * std::sin(azimuth), 1.9 + 0.3 * std::sin(3 * azimuth));
    const Eigen::Vector3d target(0, 0, 0.45);
    const Eigen::Vector3d forward = (target - centre).normalized();
    const Eigen::Vector3d right = forward.cross(Eigen::Vector3d::UnitZ()).normalized();
    const Eigen::Vector3d down = forward.cross(right);
    Eigen::Matrix3d world_from_cam;
    world_from_cam << right, down, forward;
    cv::Mat image(kHeight, kWidth, CV_8UC3);
    for (int v = 0; v < kHeight; ++v)
      for (int u = 0; u < kWidth; ++u) {
        const Eigen::Vector3d ray_cam((u + 0.5 - kWidth / 2.0) / kFocal, (v + 0.5 - kHeight / 2.0) / kFocal, 1.0);
        cv::Vec3b colour;
        Trace(centre, (world_from_cam * ray_cam).normalized(), &colour);
        image.at<cv::Vec3b>(v, u) = colour;
      }
    char name[32];
    std::snprintf(name, sizeof(name), "view_%02d.jpg", i);
    cv::imwrite((out / "images" / name).string(), image, {cv::IMWRITE_JPEG_QUALITY, 92});
    pugs::Rigid3d cam_from_world = pugs::Rigid3d::Identity();
    cam_from_world.linear() = world_from_cam.transpose();
    cam_from_world.translation() = -world_from_cam.transpose() * centre;
    const Eigen::Matrix4d m = pugs::GlCamToWorldFromCamFromWorld(cam_from_world);
    json << "    {\"file_path\": \"images/" << name << "\", \"transform_matrix\": [";
    for (int r = 0; r < 4; ++r)
      json << "[" << m(r, 0) << ", " << m(r, 1) << ", " << m(r, 2) << ", " << m(r, 3) << "]" << (r < 3 ? ", " : "");
    json << "]}" << (i + 1 < kViews ? "," : "") << "\n";
  }
  json << "  ]\n}\n";
  return 0;
}
