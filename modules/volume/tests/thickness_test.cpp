// The NeRF2Physics thickness baseline (against a plate of known mass and a slow cell count)
// and the space carving (a sphere seen from many views).
#include "pugs/volume/thickness.h"

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include <cmath>
#include <filesystem>
#include <set>
#include <tuple>

#include <unistd.h>

#include "pugs/core/error.h"
#include "pugs/volume/carving.h"
#include "test_clouds.h"

namespace pugs::volume {
namespace {

// A square plate of side L in the z = 0 plane, Gaussians every `spacing`.
GaussianCloud Plate(double side, double spacing) {
  GaussianCloud cloud;
  const int n = static_cast<int>(std::round(side / spacing));
  for (int i = 0; i <= n; ++i)
    for (int j = 0; j <= n; ++j) {
      GaussianPoint p = test::Isotropic({-side / 2 + side * i / n, -side / 2 + side * j / n, 0.0}, spacing);
      p.mat_prob[0] = 1.0f;
      cloud.push_back(p);
    }
  return cloud;
}

MaterialCandidates OneMaterial(Interval density, std::optional<Interval> thickness) {
  MaterialCandidates m;
  m.names = {"steel"};
  m.density_kg_m3 = {density};
  m.thickness_m = {thickness};
  return m;
}

TEST(ThicknessBaseline, PlateMassIsAreaTimesDensityTimesThickness) {
  const double side = 0.2;
  const GaussianCloud plate = Plate(side, 0.0005);
  const MaterialCandidates materials = OneMaterial({1000, 2000}, Interval{0.01, 0.02});
  const ThicknessEstimate t = ThicknessBaseline(plate, materials, {}, std::nullopt);
  EXPECT_NEAR(t.diag_m, side * std::sqrt(2.0), 1e-6);
  EXPECT_NEAR(t.cell_m, 0.005 * side * std::sqrt(2.0), 1e-8);
  // Slow reference: the occupied cells counted with a std::set.
  float lo_x = 1e9f, lo_y = 1e9f;
  for (const auto& p : plate) lo_x = std::min(lo_x, p.x), lo_y = std::min(lo_y, p.y);
  std::set<std::tuple<long, long, long>> cells;
  for (const auto& p : plate)
    cells.insert({static_cast<long>(std::floor((double(p.x) - lo_x) / t.cell_m)),
                  static_cast<long>(std::floor((double(p.y) - lo_y) / t.cell_m)), 0L});
  EXPECT_EQ(t.points, cells.size());
  const double area = cells.size() * t.cell_m * t.cell_m;
  EXPECT_NEAR(t.plate_mass_kg.low, area * 1000 * 0.01, 1e-9);
  EXPECT_NEAR(t.plate_mass_kg.high, area * 2000 * 0.02, 1e-9);
  EXPECT_NEAR(t.plate_volume_m3, area * 0.02, 1e-12);
  EXPECT_DOUBLE_EQ(t.cap_scale, 1.0);
  EXPECT_NEAR(t.mass_kg.low, 0.6 * area * 10, 1e-9);
  // Against the analytic plate: the cells cover the plate plus at most one cell per edge.
  EXPECT_NEAR(area / (side * side), 1.0, 4 * t.cell_m / side);
}

TEST(ThicknessBaseline, CarvedVolumeCapsAndProbabilitiesMix) {
  GaussianCloud plate = Plate(0.1, 0.0005);
  MaterialCandidates materials = OneMaterial({1000, 2000}, Interval{0.01, 0.02});
  materials.names.push_back("foam");
  materials.density_kg_m3.push_back({20, 40});
  materials.thickness_m.push_back(Interval{0.05, 0.1});
  for (auto& p : plate) p.mat_prob[0] = p.mat_prob[1] = 0.5f;
  const ThicknessEstimate free = ThicknessBaseline(plate, materials, {}, std::nullopt);
  const double area = free.points * free.cell_m * free.cell_m;
  EXPECT_NEAR(free.plate_mass_kg.high, area * 0.5 * (2000 * 0.02 + 40 * 0.1), 1e-9);
  EXPECT_NEAR(free.plate_volume_m3, area * 0.5 * (0.02 + 0.1), 1e-12);
  // A carved volume below the plates' volume scales both ends by carved / plates.
  const double carved = 0.25 * free.plate_volume_m3;
  const ThicknessEstimate capped = ThicknessBaseline(plate, materials, {}, carved);
  EXPECT_NEAR(capped.cap_scale, 0.25, 1e-12);
  EXPECT_NEAR(capped.mass_kg.low, free.mass_kg.low * 0.25, 1e-12);
  EXPECT_NEAR(capped.mass_kg.high, free.mass_kg.high * 0.25, 1e-12);
  // A larger carved volume does not raise it.
  EXPECT_DOUBLE_EQ(ThicknessBaseline(plate, materials, {}, 10 * free.plate_volume_m3).cap_scale, 1.0);
}

TEST(ThicknessBaseline, RefusesWithoutThicknessOrProbabilities) {
  GaussianCloud plate = Plate(0.1, 0.002);
  EXPECT_THROW(ThicknessBaseline(plate, OneMaterial({1000, 2000}, std::nullopt), {}, std::nullopt), DataError);
  for (auto& p : plate) p.mat_prob[0] = 0.0f;
  EXPECT_THROW(ThicknessBaseline(plate, OneMaterial({1000, 2000}, Interval{0.01, 0.02}), {}, std::nullopt), DataError);
  EXPECT_THROW(ThicknessBaseline(GaussianCloud(), OneMaterial({1000, 2000}, Interval{0.01, 0.02}), {}, std::nullopt),
               DataError);
  ThicknessOptions bad;
  bad.cell_fraction = 0.0;
  EXPECT_FALSE(bad.Check());
}

// Surface voxel centres of a square of side L in the z = 0 plane, every `spacing`.
std::vector<Eigen::Vector3f> SurfaceSquare(double side, double spacing) {
  std::vector<Eigen::Vector3f> points;
  const int n = static_cast<int>(std::round(side / spacing));
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j)
      points.emplace_back(static_cast<float>((i + 0.5) * spacing), static_cast<float>((j + 0.5) * spacing),
                          0.0f);
  return points;
}

TEST(ThicknessBaselineOnSurface, DenseSurfaceGivesAreaTimesDensityTimesThicknessAndNearestLabels) {
  // Two labelled Gaussians: steel on the left half of the square, wood on the right; a third
  // in the middle carries no probabilities and labels nothing.
  const double side = 0.1;
  GaussianCloud labels;
  labels.push_back(test::Isotropic({0.25 * side, 0.5 * side, 0.0}, 0.001));
  labels.push_back(test::Isotropic({0.75 * side, 0.5 * side, 0.0}, 0.001));
  labels.push_back(test::Isotropic({0.5 * side, 0.5 * side, 0.0}, 0.001));
  labels[0].mat_prob[0] = 1.0f;
  labels[1].mat_prob[1] = 2.0f;  // normalised
  MaterialCandidates materials = OneMaterial({7500, 8100}, Interval{0.001, 0.002});
  materials.names.push_back("wood");
  materials.density_kg_m3.push_back({600, 900});
  materials.thickness_m.push_back(Interval{0.02, 0.03});
  const ThicknessEstimate t =
      ThicknessBaselineOnSurface(SurfaceSquare(side, 0.00025), 0.00025, labels, materials, {}, std::nullopt);
  EXPECT_EQ(t.points_from, "occupancy surface voxels");
  EXPECT_NEAR(t.diag_m, (side - 0.00025) * std::sqrt(2.0), 1e-6);
  EXPECT_NEAR(t.cell_m, 0.005 * t.diag_m, 1e-9);
  // The cells cover the square plus at most one cell per edge; the labels split it in halves.
  const double area = t.points * t.cell_m * t.cell_m;
  EXPECT_NEAR(area / (side * side), 1.0, 4 * t.cell_m / side);
  const double half = side * side / 2;
  EXPECT_NEAR(t.plate_mass_kg.low / (half * (7500 * 0.001 + 600 * 0.02)), 1.0, 4 * t.cell_m / side);
  EXPECT_NEAR(t.plate_mass_kg.high / (half * (8100 * 0.002 + 900 * 0.03)), 1.0, 4 * t.cell_m / side);
  EXPECT_NEAR(t.plate_volume_m3 / (half * (0.002 + 0.03)), 1.0, 4 * t.cell_m / side);
  EXPECT_NEAR(t.mass_kg.low, 0.6 * t.plate_mass_kg.low, 1e-12);
  // Capped by a carved volume as the centres' baseline is.
  const ThicknessEstimate capped = ThicknessBaselineOnSurface(SurfaceSquare(side, 0.00025), 0.00025, labels,
                                                              materials, {}, 0.5 * t.plate_volume_m3);
  EXPECT_NEAR(capped.cap_scale, 0.5, 1e-12);
  EXPECT_NEAR(capped.mass_kg.high, 0.5 * t.mass_kg.high, 1e-12);
}

TEST(ThicknessBaselineOnSurface, CellIsNeverFinerThanThePointSpacing) {
  // Points 4 mm apart, c = 0.005 x diag = 0.7 mm: cells of c would leave holes (area x 1/32);
  // cells of the spacing hold one point each and give the area.
  const double side = 0.1, spacing = 0.004;
  GaussianCloud labels;
  labels.push_back(test::Isotropic({0.05, 0.05, 0.0}, 0.001));
  labels[0].mat_prob[0] = 1.0f;
  const MaterialCandidates materials = OneMaterial({1000, 2000}, Interval{0.01, 0.02});
  const ThicknessEstimate t =
      ThicknessBaselineOnSurface(SurfaceSquare(side, spacing), spacing, labels, materials, {}, std::nullopt);
  EXPECT_DOUBLE_EQ(t.cell_m, spacing);
  EXPECT_EQ(t.points, 25u * 25u);
  EXPECT_NEAR(t.plate_mass_kg.low, side * side * 1000 * 0.01, 1e-9);
  EXPECT_NEAR(t.plate_mass_kg.high, side * side * 2000 * 0.02, 1e-9);
}

TEST(ThicknessBaselineOnSurface, RefusesWithoutPointsLabelsOrThickness) {
  GaussianCloud labels;
  labels.push_back(test::Isotropic({0.05, 0.05, 0.0}, 0.001));
  labels[0].mat_prob[0] = 1.0f;
  const auto square = SurfaceSquare(0.1, 0.002);
  const MaterialCandidates materials = OneMaterial({1000, 2000}, Interval{0.01, 0.02});
  EXPECT_THROW(ThicknessBaselineOnSurface({}, 0.002, labels, materials, {}, std::nullopt), DataError);
  EXPECT_THROW(ThicknessBaselineOnSurface(square, 0.002, labels, OneMaterial({1000, 2000}, std::nullopt), {},
                                          std::nullopt),
               DataError);
  GaussianCloud unlabelled = labels;
  unlabelled[0].mat_prob[0] = 0.0f;
  EXPECT_THROW(ThicknessBaselineOnSurface(square, 0.002, unlabelled, materials, {}, std::nullopt), DataError);
  EXPECT_THROW(ThicknessBaselineOnSurface(square, -1.0, labels, materials, {}, std::nullopt), OptionError);
  // The centres' baseline says where its points came from too.
  EXPECT_EQ(ThicknessBaseline(Plate(0.1, 0.002), materials, {}, std::nullopt).points_from,
            "opaque Gaussian centres");
}

// Views on a sphere around a ball of radius R at the origin, their alpha masks drawn
// conservatively (a pixel is object if its centre ray passes within R plus half a pixel
// diagonal of the ball's centre), so the carved hull bounds the ball from above.
class Carving : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() / (std::string("pugs_carving_test_") += std::to_string(::getpid()));
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  // full_masks: every pixel is object (only the rendered depth can then see space free).
  io::Scene BallScene(double radius, int views, bool with_alpha = true, bool full_masks = false) {
    io::Scene scene;
    scene.root = dir_;
    scene.source_format = "transforms-blender";
    const int size = 96;
    const double f = 120.0, distance = 0.5;
    for (int v = 0; v < views; ++v) {
      // Fibonacci directions: views from every side.
      const double z = 1.0 - 2.0 * (v + 0.5) / views, r = std::sqrt(1 - z * z), phi = 2.399963 * v;
      const Eigen::Vector3d centre = distance * Eigen::Vector3d(r * std::cos(phi), r * std::sin(phi), z);
      const Eigen::Vector3d forward = -centre.normalized();
      Eigen::Vector3d up = std::abs(forward.z()) > 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitZ();
      const Eigen::Vector3d right = forward.cross(up).normalized();
      const Eigen::Vector3d down = forward.cross(right);
      Eigen::Matrix3d world_from_cam;
      world_from_cam << right, down, forward;
      io::View view;
      char name[32];
      std::snprintf(name, sizeof name, "v%03d.png", v);
      view.name = name;
      view.image_path = dir_ / view.name;
      view.camera = io::Camera::Pinhole(size, size, f, f, size / 2.0, size / 2.0);
      view.cam_from_world = Rigid3d::Identity();
      view.cam_from_world.linear() = world_from_cam.transpose();
      view.cam_from_world.translation() = -world_from_cam.transpose() * centre;
      cv::Mat image(size, size, with_alpha ? CV_8UC4 : CV_8UC3, cv::Scalar::all(255));
      for (int row = 0; row < size; ++row)
        for (int col = 0; col < size; ++col) {
          const Eigen::Vector3d ray =
              (world_from_cam * Eigen::Vector3d((col + 0.5 - size / 2.0) / f, (row + 0.5 - size / 2.0) / f, 1.0))
                  .normalized();
          // Distance of the ball centre (origin) from the ray.
          const double along = -centre.dot(ray);
          const bool hit = (centre + along * ray).norm() <= radius + 0.71 * along / f;
          if (with_alpha) image.at<cv::Vec4b>(row, col)[3] = hit || full_masks ? 255 : 0;
        }
      cv::imwrite(view.image_path.string(), image);
      scene.views.push_back(view);
    }
    return scene;
  }
  std::filesystem::path dir_;
};

TEST_F(Carving, VisualHullOfABallBoundsItFromAbove) {
  const double radius = 0.05;
  const GaussianCloud ball = test::SolidSphere(radius, 0.005);
  const io::Scene scene = BallScene(radius, 24);
  CarvingOptions options;
  options.resolution = 32;
  const CarvingResult coarse = CarveVisualHull(ball, scene, options);
  options.resolution = 96;
  const CarvingResult fine = CarveVisualHull(ball, scene, options);
  const double truth = test::BallVolume(radius);
  std::printf("carved ball: %.6g (res 32), %.6g (res 96), truth %.6g\n", coarse.volume_m3, fine.volume_m3, truth);
  EXPECT_EQ(fine.views, 24u);
  EXPECT_FALSE(fine.touches_box);
  // An upper bound of the ball (up to voxel sampling), and 24 silhouettes leave little beyond
  // the ball the conservative masks draw (radius R + half a pixel diagonal at 0.5 m).
  const double drawn = test::BallVolume(radius + 0.71 * 0.5 / 120.0);
  EXPECT_GT(fine.volume_m3, 0.99 * truth);
  EXPECT_LT(fine.volume_m3, 1.1 * drawn);
  EXPECT_GT(coarse.volume_m3, 0.95 * truth);
  EXPECT_LT(coarse.volume_m3, 1.2 * drawn);
}

TEST_F(Carving, RefusesViewsWithoutAlpha) {
  const GaussianCloud ball = test::SolidSphere(0.05, 0.005);
  EXPECT_THROW(CarveVisualHull(ball, BallScene(0.05, 3, false), {}), DataError);
  EXPECT_THROW(CarveVisualHull(ball, io::Scene(), {}), DataError);
}

TEST_F(Carving, ObservedFreeSpaceIsOutsideTheMaskOrInFrontOfTheRenderedSurface) {
  const double radius = 0.05;
  const GaussianCloud ball = test::SolidSphere(radius, 0.005);
  FreeSpaceOptions options;
  options.tolerance = 0.02;
  options.threads = 1;
  {
    // Masks drawn around the ball: far points are outside the silhouette, the ball is not.
    const ObservedFreeSpace seen(ball, BallScene(radius, 24), options);
    EXPECT_EQ(seen.views(), 24u);
    EXPECT_DOUBLE_EQ(seen.tolerance(), 0.02);
    EXPECT_TRUE(seen.SeenFree({0.0, 0.0, 0.2}));
    EXPECT_TRUE(seen.SeenFree({0.09, -0.09, 0.0}));
    EXPECT_FALSE(seen.SeenFree({0.0, 0.0, 0.0}));
    EXPECT_FALSE(seen.SeenFree({0.02, 0.01, -0.03}));
  }
  // Every pixel object: only the depth rendered from the Gaussians can see space free.
  const io::Scene full = BallScene(radius, 24, true, true);
  const ObservedFreeSpace seen(ball, full, options);
  // On the rays from two cameras to the ball's centre, 0.15 and 0.05 in front of its surface.
  for (int v : {0, 7}) {
    const Eigen::Vector3d camera_centre = full.views[v].cam_from_world.inverse().translation();
    EXPECT_TRUE(seen.SeenFree(camera_centre.normalized() * 0.2)) << "view " << v;
    EXPECT_TRUE(seen.SeenFree(camera_centre.normalized() * 0.1)) << "view " << v;
  }
  EXPECT_FALSE(seen.SeenFree({0.0, 0.0, 0.0}));  // behind the surface in every view
  EXPECT_FALSE(seen.SeenFree({0.0, 0.0, -0.045}));
  // In front of the surface by less than the tolerance in the views facing it, and past the
  // ball's edge (no surface: no evidence) in the views at right angles.
  EXPECT_FALSE(seen.SeenFree({0.0, radius + 0.005, 0.0}));
  // Seen by no view, or only past the ball where no pixel reaches opacity 0.5: no evidence.
  EXPECT_FALSE(seen.SeenFree({5.0, 0.0, 0.0}));
  {
    // Views loaded at half size (96 px images, at most 48 px): the same answers.
    FreeSpaceOptions half = options;
    half.max_image_side = 48;
    const ObservedFreeSpace coarse(ball, full, half);
    const Eigen::Vector3d camera_centre = full.views[0].cam_from_world.inverse().translation();
    EXPECT_TRUE(coarse.SeenFree(camera_centre.normalized() * 0.2));
    EXPECT_FALSE(coarse.SeenFree({0.0, 0.0, 0.0}));
    half.max_image_side = 8;
    EXPECT_THROW(ObservedFreeSpace(ball, full, half), OptionError);
  }
  options.tolerance = -1.0;
  EXPECT_THROW(ObservedFreeSpace(ball, full, options), OptionError);
  options.tolerance = 0.02;
  EXPECT_THROW(ObservedFreeSpace(ball, BallScene(radius, 3, false), options), DataError);
  EXPECT_THROW(ObservedFreeSpace(ball, io::Scene(), options), DataError);
}

}  // namespace
}  // namespace pugs::volume
