#include "synthetic_capture.h"

#include <opencv2/aruco.hpp>
#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <optional>

#include "../../../tests/tools/value_noise.h"
#include "pugs/core/atomic_file.h"
#include "pugs/io/colmap.h"

#include <random>

namespace pugs::capture::test {
namespace {

// Object: cylinder radius 0.04, z in [0, 0.08], and a sphere radius 0.045 centred at z = 0.115.
constexpr double kCylRadius = 0.04, kCylHeight = 0.08, kSphereRadius = 0.045, kSphereZ = 0.115;
constexpr double kTableRadius = 0.5, kRoomRadius = 1.6;
const Eigen::Vector3d kMarkerCentre(0.13, -0.06, 0.0);

using pugs::testing::ValueNoise;

double Fractal(const Eigen::Vector3d& p, double frequency) {
  double v = 0, amplitude = 0.5;
  for (int octave = 0; octave < 4; ++octave, amplitude *= 0.5, frequency *= 2.1) v += amplitude * ValueNoise(p * frequency);
  return std::clamp((v - 0.5) * 2.2 + 0.5, 0.0, 1.0);  // stretched contrast: SIFT needs it
}

enum class Surface { kNone, kCylinder, kSphere, kTable, kRoom };

struct Hit {
  double t = 1e30;
  Surface surface = Surface::kNone;
  Eigen::Vector3d point, normal;
};

void IntersectSphere(const Eigen::Vector3d& o, const Eigen::Vector3d& d, Hit* hit) {
  const Eigen::Vector3d c(0, 0, kSphereZ);
  const Eigen::Vector3d oc = o - c;
  const double b = oc.dot(d), disc = b * b - (oc.squaredNorm() - kSphereRadius * kSphereRadius);
  if (disc < 0) return;
  const double t = -b - std::sqrt(disc);
  if (t > 1e-9 && t < hit->t) {
    hit->t = t;
    hit->surface = Surface::kSphere;
    hit->point = o + t * d;
    hit->normal = (hit->point - c).normalized();
  }
}

void IntersectCylinder(const Eigen::Vector3d& o, const Eigen::Vector3d& d, Hit* hit) {
  const double a = d.x() * d.x() + d.y() * d.y();
  if (a > 1e-12) {
    const double b = o.x() * d.x() + o.y() * d.y(), c = o.x() * o.x() + o.y() * o.y() - kCylRadius * kCylRadius;
    const double disc = b * b - a * c;
    if (disc >= 0) {
      const double t = (-b - std::sqrt(disc)) / a;
      const double z = o.z() + t * d.z();
      if (t > 1e-9 && t < hit->t && z >= 0 && z <= kCylHeight) {
        hit->t = t;
        hit->surface = Surface::kCylinder;
        hit->point = o + t * d;
        hit->normal = Eigen::Vector3d(hit->point.x(), hit->point.y(), 0).normalized();
      }
    }
  }
  if (std::abs(d.z()) > 1e-12) {  // top cap
    const double t = (kCylHeight - o.z()) / d.z();
    const Eigen::Vector3d p = o + t * d;
    if (t > 1e-9 && t < hit->t && p.head<2>().norm() <= kCylRadius) {
      hit->t = t;
      hit->surface = Surface::kCylinder;
      hit->point = p;
      hit->normal = Eigen::Vector3d::UnitZ();
    }
  }
}

Hit TraceObject(const Eigen::Vector3d& o, const Eigen::Vector3d& d) {
  Hit hit;
  IntersectCylinder(o, d, &hit);
  IntersectSphere(o, d, &hit);
  return hit;
}

Hit Trace(const Eigen::Vector3d& o, const Eigen::Vector3d& d) {
  Hit hit = TraceObject(o, d);
  if (d.z() < 0) {
    const double t = -o.z() / d.z();
    const Eigen::Vector3d p = o + t * d;
    if (t < hit.t && p.head<2>().norm() < kTableRadius) {
      hit.t = t;
      hit.surface = Surface::kTable;
      hit.point = p;
      hit.normal = Eigen::Vector3d::UnitZ();
    }
  }
  if (hit.surface == Surface::kNone) {  // the room: a cylinder wall and floor far away
    const double a = d.x() * d.x() + d.y() * d.y();
    const double b = o.x() * d.x() + o.y() * d.y(), c = o.x() * o.x() + o.y() * o.y() - kRoomRadius * kRoomRadius;
    double t = a > 1e-12 ? (-b + std::sqrt(std::max(0.0, b * b - a * c))) / a : 1e3;
    if (d.z() < 0) t = std::min(t, (-0.75 - o.z()) / d.z());  // floor 0.75 m below the table top
    hit.t = t;
    hit.surface = Surface::kRoom;
    hit.point = o + t * d;
    hit.normal = -d;
  }
  return hit;
}

const Eigen::Vector3d kLight = Eigen::Vector3d(0.5, 0.3, 0.8).normalized();

Eigen::Vector3d Albedo(const Hit& hit, const cv::Mat& marker) {
  const Eigen::Vector3d& p = hit.point;
  switch (hit.surface) {
    case Surface::kCylinder: {
      const double v = Fractal(p, 90.0);
      return Eigen::Vector3d(0.25 + 0.7 * v, 0.12 + 0.25 * v, 0.08 + 0.1 * v);  // red-orange ceramic
    }
    case Surface::kSphere: {
      const double v = Fractal(p + Eigen::Vector3d(3, 1, 2), 80.0);
      return Eigen::Vector3d(0.1 + 0.2 * v, 0.2 + 0.5 * v, 0.35 + 0.6 * v);  // blue
    }
    case Surface::kTable: {
      const Eigen::Vector3d q = p - kMarkerCentre;
      const double half = 0.5 * 0.06 * 8.0 / 6.0;  // marker image covers 8 modules: 6 + white quiet zone
      if (!marker.empty() && std::abs(q.x()) < half && std::abs(q.y()) < half) {
        const int col = std::clamp(static_cast<int>((q.x() + half) / (2 * half) * marker.cols), 0, marker.cols - 1);
        const int row = std::clamp(static_cast<int>((half - q.y()) / (2 * half) * marker.rows), 0, marker.rows - 1);
        const double m = marker.at<std::uint8_t>(row, col) / 255.0;
        return Eigen::Vector3d::Constant(0.05 + 0.85 * m);
      }
      // Wood-like grain with fine noise.
      const double grain = 0.5 + 0.5 * std::sin(p.x() * 70.0 + 6.0 * Fractal(p, 8.0));
      const double v = 0.55 * Fractal(p, 45.0) + 0.45 * grain;
      return Eigen::Vector3d(0.45 + 0.35 * v, 0.36 + 0.25 * v, 0.24 + 0.15 * v);
    }
    case Surface::kRoom: {
      const double v = Fractal(p, 6.0);
      return Eigen::Vector3d(0.35 + 0.4 * v, 0.4 + 0.35 * v, 0.38 + 0.3 * v);
    }
    default:
      return Eigen::Vector3d::Zero();
  }
}

Eigen::Vector3d Shade(const Hit& hit, const cv::Mat& marker) {
  const Eigen::Vector3d albedo = Albedo(hit, marker);
  if (hit.surface == Surface::kRoom) return albedo;
  double diffuse = std::max(0.0, hit.normal.dot(kLight));
  if (diffuse > 0 && TraceObject(hit.point + 1e-6 * hit.normal, kLight).surface != Surface::kNone) diffuse = 0;  // shadow
  return albedo * (0.35 + 0.75 * diffuse);
}

}  // namespace

SyntheticCapture RenderSyntheticCapture(const std::filesystem::path& out, const SyntheticCaptureOptions& options) {
  SyntheticCapture truth;
  truth.options = options;
  truth.object_height_m = kSphereZ + kSphereRadius;
  cv::Mat marker;
  if (options.marker) {
    // Marker of 6x6 modules (4x4 data + black border) in an 8x8 white quiet zone, as printed.
    cv::Mat inner;
    cv::aruco::drawMarker(cv::aruco::getPredefinedDictionary(cv::aruco::DICT_4X4_50), options.marker_id, 600, inner, 1);
    marker = cv::Mat(800, 800, CV_8UC1, cv::Scalar(255));
    inner.copyTo(marker(cv::Rect(100, 100, 600, 600)));
  }
  // The renderer's marker geometry is fixed at 6 cm; other lengths scale the whole world.
  const double world_scale = options.marker_length_m / 0.06;
  std::filesystem::create_directories(out / "images");
  std::filesystem::create_directories(out / "gt_masks");
  const int w = options.width, h = options.height, ss = 3;
  const double cx = w / 2.0, cy = h / 2.0, f = options.focal_px;
  for (int i = 0; i < options.views; ++i) {
    const double azimuth = 2.0 * M_PI * i / options.views;
    const double elevation = (28.0 + 8.0 * std::sin(3.0 * azimuth)) * M_PI / 180.0;
    const double distance = 0.46 + 0.03 * std::cos(2.0 * azimuth);
    const Eigen::Vector3d target(0.02 * std::sin(azimuth), 0.0, 0.07);
    const Eigen::Vector3d centre = target + distance * Eigen::Vector3d(std::cos(elevation) * std::cos(azimuth),
                                                                      std::cos(elevation) * std::sin(azimuth),
                                                                      std::sin(elevation));
    const Eigen::Vector3d forward = (target - centre).normalized();
    const Eigen::Vector3d right = forward.cross(Eigen::Vector3d::UnitZ()).normalized();
    const Eigen::Vector3d down = forward.cross(right);
    Eigen::Matrix3d world_from_cam;
    world_from_cam << right, down, forward;
    cv::Mat image(h, w, CV_8UC3), mask(h, w, CV_8UC1);
    for (int v = 0; v < h; ++v)
      for (int u = 0; u < w; ++u) {
        Eigen::Vector3d colour = Eigen::Vector3d::Zero();
        int object = 0;
        for (int sv = 0; sv < ss; ++sv)
          for (int su = 0; su < ss; ++su) {
            const Eigen::Vector3d ray_cam((u + (su + 0.5) / ss - cx) / f, (v + (sv + 0.5) / ss - cy) / f, 1.0);
            const Hit hit = Trace(centre, (world_from_cam * ray_cam).normalized());
            colour += Shade(hit, marker);
            object += hit.surface == Surface::kCylinder || hit.surface == Surface::kSphere;
          }
        colour /= ss * ss;
        image.at<cv::Vec3b>(v, u) = cv::Vec3b(cv::saturate_cast<std::uint8_t>(255 * colour.z()),
                                              cv::saturate_cast<std::uint8_t>(255 * colour.y()),
                                              cv::saturate_cast<std::uint8_t>(255 * colour.x()));
        mask.at<std::uint8_t>(v, u) = 2 * object > ss * ss ? 255 : 0;
      }
    char name[32];
    std::snprintf(name, sizeof(name), "view_%02d.png", i);
    cv::imwrite((out / "images" / name).string(), image);
    cv::imwrite((out / "gt_masks" / name).string(), mask);
    Rigid3d cam_from_world = Rigid3d::Identity();
    cam_from_world.linear() = world_from_cam.transpose();
    cam_from_world.translation() = -world_from_cam.transpose() * (centre * world_scale);
    truth.names.push_back(name);
    truth.cam_from_world.push_back(cam_from_world);
  }
  truth.object_height_m *= world_scale;
  // The true poses, for alignment checks (nerfstudio form).
  std::string json = "{\n  \"fl_x\": " + std::to_string(f) + ", \"fl_y\": " + std::to_string(f) +
                     ", \"cx\": " + std::to_string(cx) + ", \"cy\": " + std::to_string(cy) + ", \"w\": " +
                     std::to_string(w) + ", \"h\": " + std::to_string(h) + ",\n  \"frames\": [\n";
  for (std::size_t i = 0; i < truth.names.size(); ++i) {
    const Eigen::Matrix4d m = GlCamToWorldFromCamFromWorld(truth.cam_from_world[i]);
    char row[512];
    json += "    {\"file_path\": \"images/" + truth.names[i] + "\", \"transform_matrix\": [";
    for (int r = 0; r < 4; ++r) {
      std::snprintf(row, sizeof row, "[%.17g, %.17g, %.17g, %.17g]%s", m(r, 0), m(r, 1), m(r, 2), m(r, 3), r < 3 ? ", " : "");
      json += row;
    }
    json += std::string("]}") + (i + 1 < truth.names.size() ? "," : "") + "\n";
  }
  json += "  ]\n}\n";
  WriteTextAtomically(out / "transforms.json", json);
  return truth;
}

void WriteTruthAsColmap(const std::filesystem::path& capture_dir, const SyntheticCapture& truth,
                        const std::filesystem::path& out, double scale, double yaw, const Eigen::Vector3d& shift,
                        int object_points, int table_points) {
  const double world_scale = truth.options.marker_length_m / 0.06;
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  std::normal_distribution<double> noise(0.0, 0.3);
  struct Sample {
    Eigen::Vector3d x, normal;  // renderer frame
    bool object;
  };
  std::vector<Sample> samples;
  for (int i = 0; i < object_points; ++i) {
    const double a = 2 * M_PI * uniform(rng);
    if (i % 2 == 0) {
      const double z = kCylHeight * uniform(rng);
      samples.push_back({Eigen::Vector3d(kCylRadius * std::cos(a), kCylRadius * std::sin(a), z),
                         Eigen::Vector3d(std::cos(a), std::sin(a), 0), true});
    } else {
      const double cz = 2 * uniform(rng) - 1, sz = std::sqrt(1 - cz * cz);
      const Eigen::Vector3d n(sz * std::cos(a), sz * std::sin(a), cz);
      const Eigen::Vector3d x = Eigen::Vector3d(0, 0, kSphereZ) + kSphereRadius * n;
      if (x.head<2>().norm() < kCylRadius && x.z() < kCylHeight + 1e-3) continue;  // inside the cylinder
      samples.push_back({x, n, true});
    }
  }
  for (int i = 0; i < table_points; ++i) {
    const double r = 0.42 * std::sqrt(uniform(rng)), a = 2 * M_PI * uniform(rng);
    const Eigen::Vector3d x(r * std::cos(a), r * std::sin(a), 0.0);
    if (x.head<2>().norm() < kCylRadius) continue;
    samples.push_back({x, Eigen::Vector3d::UnitZ(), false});
  }
  const Eigen::Matrix3d rz = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  auto model_from_render = [&](const Eigen::Vector3d& x) -> Eigen::Vector3d { return scale * rz * (world_scale * x) + shift; };
  io::ColmapModel model;
  const SyntheticCaptureOptions& o = truth.options;
  model.cameras[1] = io::Camera::Pinhole(o.width, o.height, o.focal_px, o.focal_px, o.width / 2.0, o.height / 2.0);
  for (std::size_t i = 0; i < samples.size(); ++i) {
    io::ColmapPoint3D point;
    point.point3D_id = i + 1;
    point.xyz = model_from_render(samples[i].x);
    model.points3D[point.point3D_id] = point;
  }
  std::filesystem::create_directories(out / "images");
  for (std::size_t v = 0; v < truth.names.size(); ++v) {
    std::filesystem::copy_file(capture_dir / "images" / truth.names[v], out / "images" / truth.names[v],
                               std::filesystem::copy_options::overwrite_existing);
    const cv::Mat gt = cv::imread((capture_dir / "gt_masks" / truth.names[v]).string(), cv::IMREAD_GRAYSCALE);
    const Rigid3d& pose = truth.cam_from_world[v];  // metres world
    const Eigen::Vector3d centre_render = CameraCentre(pose) / world_scale;
    io::ColmapImage image;
    image.image_id = static_cast<std::uint32_t>(v + 1);
    image.camera_id = 1;
    image.name = truth.names[v];
    Rigid3d cam_from_model = Rigid3d::Identity();
    cam_from_model.linear() = pose.linear() * rz.transpose();
    cam_from_model.translation() = scale * pose.translation() - pose.linear() * rz.transpose() * shift;
    image.SetCamFromWorld(cam_from_model);
    for (std::size_t i = 0; i < samples.size(); ++i) {
      const Sample& s = samples[i];
      if (s.normal.dot(centre_render - s.x) <= 0) continue;  // back-facing
      const Eigen::Vector3d q = pose * (world_scale * s.x);
      if (q.z() <= 0) continue;
      const Eigen::Vector2d px = ProjectPinhole(q, o.focal_px, o.focal_px, o.width / 2.0, o.height / 2.0);
      const int col = static_cast<int>(px.x()), row = static_cast<int>(px.y());
      if (col < 1 || row < 1 || col >= o.width - 1 || row >= o.height - 1) continue;
      // Occlusion from the true masks: object points must be inside, table points outside.
      const bool inside = gt.at<std::uint8_t>(row, col) != 0;
      if (inside != s.object) continue;
      if (s.object && TraceObject(centre_render, (s.x - centre_render).normalized()).t <
                          (s.x - centre_render).norm() - 1e-5)
        continue;  // hidden behind the other part
      image.points2D.push_back(px + Eigen::Vector2d(noise(rng), noise(rng)));
      image.point3D_ids.push_back(i + 1);
      model.points3D[i + 1].track.push_back({image.image_id, static_cast<std::uint32_t>(image.points2D.size() - 1)});
    }
    model.images[image.image_id] = image;
  }
  for (auto it = model.points3D.begin(); it != model.points3D.end();) it = it->second.track.size() < 2 ? model.points3D.erase(it) : std::next(it);
  // Observations of dropped points would dangle: mark them as "no point".
  for (auto& [id, image] : model.images)
    for (auto& p : image.point3D_ids)
      if (!model.points3D.count(p)) p = io::kInvalidPoint3DId;
  io::WriteColmapModelBinary(model, out / "sparse");
}

}  // namespace pugs::capture::test
