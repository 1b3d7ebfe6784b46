#include "pugs/volume/occupancy.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <random>

#include "pugs/core/error.h"
#include "pugs/volume/hull.h"
#include "test_clouds.h"

namespace pugs::volume {
namespace {

double RelativeError(double value, double truth) { return std::abs(value - truth) / truth; }

void PrintTable(const char* name, std::size_t gaussians, const OccupancyResult& result, double shell_truth,
                double enclosed_truth) {
  std::printf("%s, %zu Gaussians (shell truth %.6g, enclosed truth %.6g)\n", name, gaussians, shell_truth,
              enclosed_truth);
  for (const auto& l : result.levels)
    std::printf("  h %.5f  occupied %.6g (%+.2f%%)  closed %.6g  enclosed %.6g (%+.2f%%)  small %zu  %.2f s\n",
                l.voxel_size, l.occupied_volume_m3, 100 * (l.occupied_volume_m3 / shell_truth - 1),
                l.closed_volume_m3, l.enclosed_volume_m3, 100 * (l.enclosed_volume_m3 / enclosed_truth - 1),
                l.too_small_count, l.seconds);
}

// Finest level within 2%, and no worse than the coarsest.
void ExpectConverges(const OccupancyResult& result, double shell_truth, double enclosed_truth) {
  const auto& coarse = result.levels.front();
  const auto& fine = result.levels.back();
  EXPECT_LT(RelativeError(fine.occupied_volume_m3, shell_truth), 0.02);
  EXPECT_LT(RelativeError(fine.enclosed_volume_m3, enclosed_truth), 0.02);
  EXPECT_LE(RelativeError(fine.enclosed_volume_m3, enclosed_truth),
            RelativeError(coarse.enclosed_volume_m3, enclosed_truth) + 1e-3);
  EXPECT_LE(RelativeError(fine.occupied_volume_m3, shell_truth),
            RelativeError(coarse.occupied_volume_m3, shell_truth) + 1e-3);
  for (std::size_t i = 1; i < result.levels.size(); ++i)
    EXPECT_NEAR(result.levels[i].voxel_size * 2, result.levels[i - 1].voxel_size, 1e-12);
}

TEST(Occupancy, SolidSphere) {
  const GaussianCloud cloud = test::SolidSphere(0.1, 0.01);
  OccupancyOptions options;
  options.voxel_size = 0.0025;
  options.convergence_levels = 3;
  const OccupancyResult result = ComputeOccupancy(cloud, options);
  ASSERT_EQ(result.levels.size(), 3u);
  const double truth = test::BallVolume(0.1);
  PrintTable("solid sphere R 0.1", cloud.size(), result, truth, truth);
  ExpectConverges(result, truth, truth);
  EXPECT_EQ(result.levels.back().too_small_count, 0u);
  // The surface voxels: the enclosed voxels with a face neighbour outside, all near the sphere;
  // per unit area a surface of normal n has max_i |n_i| / h^2 of them, 0.81 on average over a
  // sphere (measured 16 342 against area / h^2 = 20 106).
  const double h = result.voxel_size, area_voxels = 4 * std::numbers::pi * 0.01 / (h * h);
  EXPECT_GT(result.surface_voxels.size(), 0.7 * area_voxels);
  EXPECT_LT(result.surface_voxels.size(), 0.9 * area_voxels);
  for (const auto& v : result.surface_voxels) {
    EXPECT_GT(v.cast<double>().norm(), 0.1 - 3 * h);
    EXPECT_LT(v.cast<double>().norm(), 0.1 + 2 * h);
  }
  // The enclosed voxels (few enough to keep every one) add up to the enclosed volume.
  EXPECT_EQ(result.enclosed_voxel_stride, 1);
  EXPECT_NEAR(result.enclosed_voxels.size() * result.enclosed_voxel_volume_m3,
              result.levels.back().enclosed_volume_m3, 1e-9 * truth);
  // Isotropic Gaussians: the union of balls is the same shape.
  ASSERT_TRUE(result.particle_level_set.has_value());
  std::printf("  particle level set %.6g (%+.2f%%), below min radius %zu\n", result.particle_level_set->volume_m3,
              100 * (result.particle_level_set->volume_m3 / truth - 1), result.particle_level_set->min_count);
  EXPECT_LT(RelativeError(result.particle_level_set->volume_m3, truth), 0.02);
  EXPECT_EQ(result.particle_level_set->min_count, 0u);
}

TEST(Occupancy, SolidBox) {
  const Eigen::Vector3d edges(0.2, 0.1, 0.06);
  const GaussianCloud cloud = test::SolidBox(edges, 0.0025);
  OccupancyOptions options;
  options.voxel_size = 0.000625;
  options.convergence_levels = 3;
  const OccupancyResult result = ComputeOccupancy(cloud, options);
  // The cloud fills the box with edges rounded to 2 sigma; that shape is 0.6% below the box.
  const double truth = test::RoundedBoxVolume(edges, 0.005);
  EXPECT_NEAR(truth / edges.prod(), 0.9936, 1e-3);
  PrintTable("box 0.2 x 0.1 x 0.06", cloud.size(), result, truth, truth);
  ExpectConverges(result, truth, truth);
  EXPECT_LT(RelativeError(result.levels.back().enclosed_volume_m3, edges.prod()), 0.02);
}

TEST(Occupancy, HollowShellEnclosesItsCavity) {
  const double r_in = 0.07, r_out = 0.1;
  const GaussianCloud cloud = test::HollowShell(r_in, r_out, 0.003);
  OccupancyOptions options;
  options.voxel_size = 0.001;
  options.convergence_levels = 3;
  const OccupancyResult result = ComputeOccupancy(cloud, options);
  const double shell = test::BallVolume(r_out) - test::BallVolume(r_in), enclosed = test::BallVolume(r_out);
  PrintTable("hollow shell 0.07-0.1", cloud.size(), result, shell, enclosed);
  ExpectConverges(result, shell, enclosed);
  EXPECT_LT(RelativeError(result.levels.back().closed_volume_m3, shell), 0.02);
}

TEST(Occupancy, AutomaticVoxelSizeAndClosing) {
  const GaussianCloud cloud = test::SolidSphere(0.1, 0.01);
  EXPECT_NEAR(AutoVoxelSize(cloud, 2.0), 0.01, 1e-6);  // half the median 2-sigma radius
  OccupancyOptions options;
  options.convergence_levels = 2;
  options.refine_tolerance = 0.0;  // the starting size as it is
  const OccupancyResult result = ComputeOccupancy(cloud, options);
  EXPECT_EQ(result.refine_stop, "given");
  EXPECT_EQ(result.refinements, 0);
  EXPECT_TRUE(result.voxel_size_automatic);
  EXPECT_TRUE(result.closing_automatic);
  EXPECT_NEAR(result.voxel_size, 0.01, 1e-6);
  EXPECT_NEAR(result.closing_distance, 0.02, 1e-6);
  EXPECT_EQ(result.levels.back().closing_iterations, 2);
}

TEST(Occupancy, AutomaticVoxelSizeIsHalvedUntilTheVolumeSettles) {
  const double radius = 0.1;
  const GaussianCloud cloud = test::SolidSphere(radius, 0.01);
  const double truth = test::BallVolume(radius);
  OccupancyOptions options;
  options.convergence_levels = 3;
  options.refine_tolerance = 0.005;
  options.particle_level_set = false;
  const OccupancyResult result = ComputeOccupancy(cloud, options);
  EXPECT_EQ(result.refine_stop, "converged");
  ASSERT_GE(result.refinements, 1);
  EXPECT_NEAR(result.initial_voxel_size, AutoVoxelSize(cloud, options.sigma_k), 1e-12);
  EXPECT_DOUBLE_EQ(result.voxel_size, std::ldexp(result.initial_voxel_size, -result.refinements));
  ASSERT_EQ(result.levels.size(), 3u);
  for (std::size_t i = 0; i < result.levels.size(); ++i)
    EXPECT_DOUBLE_EQ(result.levels[i].voxel_size, std::ldexp(result.voxel_size, 2 - static_cast<int>(i)));
  // It stopped at the first size whose volume is within the tolerance of the next coarser one's.
  const auto change = [&](std::size_t fine) {
    return std::abs(result.levels[fine].enclosed_volume_m3 - result.levels[fine - 1].enclosed_volume_m3) /
           result.levels[fine].enclosed_volume_m3;
  };
  EXPECT_DOUBLE_EQ(result.refine_change, change(2));
  EXPECT_LE(result.refine_change, options.refine_tolerance);
  EXPECT_GT(change(1), options.refine_tolerance);
  EXPECT_LT(RelativeError(result.levels.back().enclosed_volume_m3, truth), 0.01);

  // The same cloud with a refinement memory budget the first halving does not fit: the start.
  OccupancyOptions tight = options;
  tight.refine_max_memory_mb = EstimateOccupancyMemoryMb(cloud, options.sigma_k, result.initial_voxel_size, 2) * 1.5;
  const OccupancyResult stopped = ComputeOccupancy(cloud, tight);
  EXPECT_EQ(stopped.refine_stop, "memory");
  EXPECT_EQ(stopped.refinements, 0);
  EXPECT_DOUBLE_EQ(stopped.voxel_size, result.initial_voxel_size);
  EXPECT_GT(stopped.refine_change, options.refine_tolerance);

  // A refinement budget above the hard cap stops at the cap instead of failing there.
  OccupancyOptions capped = tight;
  capped.refine_max_memory_mb = 1e6;
  capped.max_memory_mb = tight.refine_max_memory_mb;
  const OccupancyResult at_cap = ComputeOccupancy(cloud, capped);
  EXPECT_EQ(at_cap.refine_stop, "memory");
  EXPECT_EQ(at_cap.refinements, 0);

  OccupancyOptions limited = options;
  limited.refine_max_halvings = 0;
  EXPECT_EQ(ComputeOccupancy(cloud, limited).refine_stop, "limit");

  OccupancyOptions given = options;
  given.voxel_size = result.initial_voxel_size;
  const OccupancyResult fixed = ComputeOccupancy(cloud, given);
  EXPECT_EQ(fixed.refine_stop, "given");
  EXPECT_EQ(fixed.refinements, 0);
  EXPECT_DOUBLE_EQ(fixed.levels.back().enclosed_volume_m3, stopped.levels.back().enclosed_volume_m3);
}

TEST(Occupancy, CountsGaussiansTooSmallForTheGrid) {
  GaussianCloud cloud = test::SolidSphere(0.1, 0.01);
  for (int i = 0; i < 10; ++i) cloud.push_back(test::Isotropic({0.3 + 0.01 * i, 0, 0}, 1e-4));
  OccupancyOptions options;
  options.voxel_size = 0.005;
  options.convergence_levels = 1;
  const OccupancyResult result = ComputeOccupancy(cloud, options);
  EXPECT_EQ(result.levels.back().too_small_count, 10u);
  ASSERT_TRUE(result.particle_level_set.has_value());
  EXPECT_EQ(result.particle_level_set->min_count, 10u);  // OpenVDB skips the same ten
  // Each still occupies the voxel holding its centre.
  const double ball = test::BallVolume(0.1), voxel = std::pow(0.005, 3);
  EXPECT_NEAR(result.levels.back().occupied_volume_m3, ball, 0.03 * ball + 10 * voxel);
}

TEST(Occupancy, RefusesAVoxelSizeOverTheMemoryCap) {
  const GaussianCloud cloud = test::SolidSphere(0.1, 0.01);
  OccupancyOptions options;
  options.voxel_size = 1e-5;
  options.max_memory_mb = 64;
  try {
    ComputeOccupancy(cloud, options, std::filesystem::temp_directory_path() / "pugs_never_written.vdb");
    FAIL() << "expected OptionError";
  } catch (const OptionError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("needs about"), std::string::npos) << what;
    EXPECT_NE(what.find("MiB"), std::string::npos) << what;
    EXPECT_NE(what.find("at least"), std::string::npos) << what;
  }
  EXPECT_FALSE(std::filesystem::exists(std::filesystem::temp_directory_path() / "pugs_never_written.vdb"));
  // The voxel size the message suggests fits.
  int dims[3];
  const double need = EstimateOccupancyMemoryMb(cloud, 2.0, 1e-5, 1, dims);
  EXPECT_GT(need, 64);
}

TEST(Occupancy, RefusesEmptyInputAndBadOptions) {
  EXPECT_THROW(ComputeOccupancy(GaussianCloud(), {}), DataError);
  OccupancyOptions options;
  options.sigma_k = 0;
  EXPECT_THROW(ComputeOccupancy(test::SolidSphere(0.1, 0.01), options), OptionError);
}

TEST(Occupancy, WritesGridsThatReadBack) {
  const GaussianCloud cloud = test::SolidSphere(0.05, 0.005);
  const auto dir = std::filesystem::temp_directory_path() / "pugs_volume_vdb_test";
  std::filesystem::remove_all(dir);
  OccupancyOptions options;
  options.convergence_levels = 2;
  const auto path = dir / "occupancy.vdb";
  const OccupancyResult result = ComputeOccupancy(cloud, options, path);
  ASSERT_TRUE(std::filesystem::exists(path));
  const auto& fine = result.levels.back();
  const VdbGridSummary occupied = ReadVdbGridSummary(path, "occupied");
  const VdbGridSummary enclosed = ReadVdbGridSummary(path, "enclosed");
  const VdbGridSummary closed = ReadVdbGridSummary(path, "closed");
  EXPECT_EQ(occupied.active_voxels, fine.occupied_voxels);
  EXPECT_EQ(closed.active_voxels, fine.closed_voxels);
  EXPECT_EQ(enclosed.active_voxels, fine.enclosed_voxels);
  EXPECT_NEAR(occupied.voxel_size, result.voxel_size, 1e-12);
  EXPECT_THROW(ReadVdbGridSummary(path, "nonexistent"), DataError);
  EXPECT_THROW(ReadVdbGridSummary(dir / "missing.vdb", "occupied"), DataError);
  std::filesystem::remove_all(dir);
}

TEST(Hull, ConvexHullAndAlphaShapeOfASphere) {
  GaussianCloud cloud;
  test::AddSphereSurface(cloud, 0.1, 0.005, 0.001);
  const HullVolume hull = ConvexHullVolume(cloud);
  EXPECT_LT(RelativeError(hull.volume_m3, test::BallVolume(0.1)), 0.01);
  // Centres on a surface only: the alpha shape is empty unless alpha exceeds the radius.
  EXPECT_LT(AlphaShapeVolume(cloud, 0.05).volume_m3, 0.01 * test::BallVolume(0.1));
  // Centres filling the ball of radius 0.08 on a 0.01 lattice: alpha 0.02 recovers it.
  const GaussianCloud solid = test::SolidSphere(0.1, 0.01);
  const HullVolume alpha = AlphaShapeVolume(solid, 0.02);
  EXPECT_LT(RelativeError(alpha.volume_m3, test::BallVolume(0.08)), 0.02);
  EXPECT_LE(alpha.volume_m3, ConvexHullVolume(solid).volume_m3 * (1 + 1e-9));
  GaussianCloud flat;
  for (int i = 0; i < 10; ++i) flat.push_back(test::Isotropic({0.01 * i, 0.02 * (i % 3), 0}, 0.001));
  EXPECT_THROW(ConvexHullVolume(flat), DataError);
}

// The hull's volume does not depend on the order of the centres, to the last bit (reruns
// give byte-identical reports).
TEST(Hull, ConvexHullVolumeDoesNotDependOnThePointOrder) {
  GaussianCloud cloud;
  test::AddSphereSurface(cloud, 0.1, 0.005, 0.001);
  const double volume = ConvexHullVolume(cloud).volume_m3;
  std::mt19937 rng(3);
  for (int trial = 0; trial < 3; ++trial) {
    std::shuffle(cloud.begin(), cloud.end(), rng);
    EXPECT_EQ(ConvexHullVolume(cloud).volume_m3, volume);
  }
}

}  // namespace
}  // namespace pugs::volume

namespace pugs::volume {
namespace {

// An open box "cup": Gaussians of radius r = 2 sigma on the mid-surface of its bottom and four
// walls (an a x a square at z = 0 and walls up to H, a = 0.1 - 2r, H = 0.07; step r/4, so the
// dimples between the balls are 1.6% of r deep), whose union is a wall of thickness 2r with a
// rounded rim; `upside_down` mirrors it in z.
GaussianCloud OpenCup(double sigma, bool upside_down = false) {
  GaussianCloud cloud;
  const double r = 2 * sigma, step = r / 4, half = 0.05 - r, height = 0.07;
  const int n = static_cast<int>(std::round(2 * half / step)), m = static_cast<int>(std::round(height / step));
  auto add = [&](double x, double y, double z) { cloud.push_back(test::Isotropic({x, y, upside_down ? -z : z}, sigma)); };
  for (int i = 0; i <= n; ++i)
    for (int j = 0; j <= n; ++j) add(-half + 2 * half * i / n, -half + 2 * half * j / n, 0.0);
  for (int k = 1; k <= m; ++k)
    for (int i = 0; i <= n; ++i) {
      const double t = -half + 2 * half * i / n, z = height * k / m;
      add(t, -half, z);
      add(t, half, z);
      add(-half, t, z);
      add(half, t, z);
    }
  return cloud;
}

// The filled cup below its rim (the capped truth of CappingFillsAnOpenCupToItsRim without the
// part beyond the rim): the Minkowski sum of the a x a x H box with the ball of radius r, top face
// excluded.
double FilledCupVolume(double r, double H) {
  const double pi = std::numbers::pi, a = 0.1 - 2 * r;
  return a * a * H + a * a * r + 4 * a * H * r + (4 * a + 4 * H) * pi * r * r / 4 +
         2.0 / 3.0 * pi * r * r * r;
}

// One level at 1.25 mm, no particle level set: the cup tests' grid.
OccupancyOptions CupOptions() {
  OccupancyOptions options;
  options.voxel_size = 0.00125;
  options.convergence_levels = 1;
  options.particle_level_set = false;
  return options;
}

TEST(Occupancy, SupportPlaneClosesABottomThatRestsOnIt) {
  // The cup upside down: its opening at z = -0.07 rests on a table there, as a captured
  // object's unseen bottom does. Without the support the flood fill enters the opening.
  const double sigma = 0.0025, r = 2 * sigma, H = 0.07;
  const GaussianCloud down = OpenCup(sigma, true);
  OccupancyOptions options = CupOptions();
  const OccupancyLevel open = ComputeOccupancy(down, options).levels.back();
  ASSERT_TRUE(ParseSupportDirection("+z", &options));
  options.support_offset = -H;
  const OccupancyResult result = ComputeOccupancy(down, options);
  const OccupancyLevel& rest = result.levels.back();
  // Truth: the filled cup on the object's side of the plane.
  const double truth = FilledCupVolume(r, H);
  const double wall_truth = (0.09 * 0.09 + 4 * 0.09 * 0.07) * 2 * r;
  std::printf("cup on a table: enclosed %.6g without the support, %.6g with it (truth %.6g, %+.2f%%)\n",
              open.enclosed_volume_m3, rest.enclosed_volume_m3, truth,
              100 * (rest.enclosed_volume_m3 / truth - 1));
  EXPECT_LT(RelativeError(open.enclosed_volume_m3, wall_truth), 0.1);
  EXPECT_LT(RelativeError(rest.enclosed_volume_m3, truth), 0.03);  // the capped cup: +1.9% at this size
  EXPECT_EQ(result.support_axis, 2);
  EXPECT_FALSE(result.support_negative);
  // The other side of the same plane (the object below it) keeps only the rim's voxel layer
  // whose centres lie on the plane.
  ASSERT_TRUE(ParseSupportDirection("-z", &options));
  EXPECT_LT(ComputeOccupancy(down, options).levels.back().enclosed_volume_m3, 0.05 * open.enclosed_volume_m3);
  // A plane below everything changes nothing.
  ASSERT_TRUE(ParseSupportDirection("+z", &options));
  options.support_offset = -1.0;
  EXPECT_EQ(ComputeOccupancy(down, options).levels.back().enclosed_voxels, open.enclosed_voxels);
  options.support_offset = -1e300;  // far away: no overflow, nothing changes
  EXPECT_EQ(ComputeOccupancy(down, options).levels.back().enclosed_voxels, open.enclosed_voxels);
  options.support_offset = 1e300;  // everything beyond the plane
  EXPECT_EQ(ComputeOccupancy(down, options).levels.back().enclosed_voxels, 0u);
  EXPECT_FALSE(ParseSupportDirection("down", &options));
}

TEST(Occupancy, SeenFreeSpaceClosesABottomNoViewSaw) {
  // The cup upside down, its opening at z = -H unseen (as a captured object's bottom): the
  // predicate sees free everything outside the cup's footprint and below the opening's plane,
  // nothing inside. The exterior cannot come in through the opening, so the enclosed volume is
  // the filled cup, as with a support plane at the opening.
  const double sigma = 0.0025, r = 2 * sigma, H = 0.07;
  const GaussianCloud down = OpenCup(sigma, true);
  OccupancyOptions options = CupOptions();
  const OccupancyLevel open = ComputeOccupancy(down, options).levels.back();
  std::size_t calls = 0;
  const SeenFree seen_free = [&](const Eigen::Vector3d& x) {
    ++calls;
    const double half = 0.05 + r;  // the cup's outer footprint
    return std::abs(x.x()) > half || std::abs(x.y()) > half || x.z() < -H;
  };
  const OccupancyResult result = ComputeOccupancy(down, options, {}, seen_free);
  const OccupancyLevel& closed = result.levels.back();
  const double truth = FilledCupVolume(r, H);
  std::printf(
      "cup with an unseen opening: enclosed %.6g without the free space, %.6g with it (truth %.6g, "
      "%+.2f%%)\n",
      open.enclosed_volume_m3, closed.enclosed_volume_m3, truth,
      100 * (closed.enclosed_volume_m3 / truth - 1));
  EXPECT_TRUE(result.free_space);
  EXPECT_LT(RelativeError(closed.enclosed_volume_m3, truth), 0.03);
  EXPECT_GT(closed.unseen_voxels, 0u);
  EXPECT_GE(calls, closed.unseen_voxels);
  // A predicate that sees everything free changes nothing.
  const OccupancyResult all_free =
      ComputeOccupancy(down, options, {}, [](const Eigen::Vector3d&) { return true; });
  EXPECT_EQ(all_free.levels.back().enclosed_voxels, open.enclosed_voxels);
  EXPECT_EQ(all_free.levels.back().unseen_voxels, 0u);
  EXPECT_FALSE(ComputeOccupancy(down, options).free_space);
}

TEST(Occupancy, CappingFillsAnOpenCupToItsRim) {
  const double sigma = 0.0025, r = 2 * sigma;
  const GaussianCloud cup = OpenCup(sigma);
  OccupancyOptions options;
  options.voxel_size = 0.00125;
  options.convergence_levels = 2;
  options.particle_level_set = false;
  ASSERT_TRUE(ParseCapDirection("+z", &options));
  const OccupancyResult result = ComputeOccupancy(cup, options);
  const OccupancyLevel& fine = result.levels.back();
  // Truth: everything inside the outer surface up to the rim. Below z = H the Minkowski sum of
  // the a x a x H box with the ball (top face excluded): box, bottom and side slabs, quarter
  // cylinders on the bottom and vertical edges, eighth balls at the bottom corners; above H,
  // slices of area a^2 + 4 a w + pi w^2 with w = sqrt(r^2 - d^2) up to d = r.
  const double pi = std::numbers::pi, a = 0.1 - 2 * r, H = 0.07;
  const double below = a * a * H + a * a * r + 4 * a * H * r + (4 * a + 4 * H) * pi * r * r / 4 + 2.0 / 3.0 * pi * r * r * r;
  const double above = a * a * r + a * pi * r * r + 2.0 / 3.0 * pi * r * r * r;
  const double capped_truth = below + above;
  const double wall_truth = (0.09 * 0.09 + 4 * 0.09 * 0.07) * 2 * r;  // mid-surface area x thickness
  std::printf("open cup: enclosed %.6g (walls ~%.6g), capped %.6g (truth %.6g, %+.2f%%), coarse capped %.6g\n",
              fine.enclosed_volume_m3, wall_truth, fine.capped_volume_m3, capped_truth,
              100 * (fine.capped_volume_m3 / capped_truth - 1), result.levels.front().capped_volume_m3);
  EXPECT_TRUE(result.capped);
  EXPECT_LT(RelativeError(fine.capped_volume_m3, capped_truth), 0.02);
  EXPECT_LT(RelativeError(fine.enclosed_volume_m3, wall_truth), 0.1);  // the cavity is not enclosed
  EXPECT_LE(RelativeError(fine.capped_volume_m3, capped_truth),
            RelativeError(result.levels.front().capped_volume_m3, capped_truth) + 1e-3);
  // Slices: the one normal to x shows the capped cavity (label 3) and the walls (2).
  ASSERT_EQ(result.slices.size(), 3u);
  const auto& labels = result.slices[0].labels;
  EXPECT_GT(std::count(labels.begin(), labels.end(), 3), 100);
  EXPECT_GT(std::count(labels.begin(), labels.end(), 2), 100);

  // Without capping, nothing is capped; upside down, +z finds no bowl and -z does.
  options.cap_up_axis = -1;
  EXPECT_EQ(ComputeOccupancy(cup, options).levels.back().capped_voxels, 0u);
  const GaussianCloud down = OpenCup(sigma, true);
  ASSERT_TRUE(ParseCapDirection("+z", &options));
  const OccupancyLevel wrong_way = ComputeOccupancy(down, options).levels.back();
  EXPECT_EQ(wrong_way.capped_voxels, wrong_way.enclosed_voxels);
  ASSERT_TRUE(ParseCapDirection("-z", &options));
  EXPECT_LT(RelativeError(ComputeOccupancy(down, options).levels.back().capped_volume_m3, capped_truth), 0.02);
  EXPECT_FALSE(ParseCapDirection("up", &options));
  EXPECT_FALSE(ParseCapDirection("+w", &options));
}

}  // namespace
}  // namespace pugs::volume

// Density mode of the occupancy (OccupancyMode::kDensity): analytic clouds whose summed
// density is 1 inside and crosses 1/2 on the shape's surface, and the summed field against a
// slow reference on a tiny grid.
namespace pugs::volume {
namespace {

double RelErr(double value, double truth) { return std::abs(value - truth) / truth; }

OccupancyOptions DensityOptions(double voxel_size, int levels) {
  OccupancyOptions options;
  options.mode = OccupancyMode::kDensity;
  options.voxel_size = voxel_size;
  options.convergence_levels = levels;
  options.particle_level_set = false;
  return options;
}

void PrintDensity(const char* name, std::size_t n, const OccupancyResult& r, double shell, double enclosed) {
  std::printf("density mode, %s, %zu Gaussians (shell truth %.6g, enclosed truth %.6g)\n", name, n, shell, enclosed);
  for (const auto& l : r.levels)
    std::printf("  h %.5f  occupied %.6g (%+.2f%%)  enclosed %.6g (%+.2f%%)  %.2f s\n", l.voxel_size,
                l.occupied_volume_m3, 100 * (l.occupied_volume_m3 / shell - 1), l.enclosed_volume_m3,
                100 * (l.enclosed_volume_m3 / enclosed - 1), l.seconds);
}

// Finest level within 2%, and converging: each halving of the voxel changes the volumes less
// than the one before. (The converged value sits below the nominal truth by the curvature,
// about 3 sigma^2 / R^2, and the 3-sigma truncation, which lowers the inside sum to 0.97 and
// moves the 0.5 level 0.04 sigma inwards; a coarse level can land closer by chance.)
void ExpectDensityConverges(const OccupancyResult& r, double shell, double enclosed) {
  ASSERT_EQ(r.levels.size(), 3u);
  const auto& fine = r.levels.back();
  EXPECT_EQ(r.mode, OccupancyMode::kDensity);
  EXPECT_LT(RelErr(fine.occupied_volume_m3, shell), 0.02);
  EXPECT_LT(RelErr(fine.enclosed_volume_m3, enclosed), 0.02);
  auto step = [&](std::size_t i, bool occupied) {
    const auto value = [&](std::size_t l) {
      return occupied ? r.levels[l].occupied_volume_m3 : r.levels[l].enclosed_volume_m3;
    };
    return std::abs(value(i) - value(i - 1));
  };
  EXPECT_LE(step(2, true), step(1, true));
  EXPECT_LE(step(2, false), step(1, false));
  EXPECT_EQ(fine.too_small_count, 0u);
}

TEST(DensityOccupancy, SolidSphere) {
  const double radius = 0.1, s = 0.005;
  const GaussianCloud cloud =
      test::DensityLattice([&](const Eigen::Vector3d& c) { return c.norm() < radius; }, Eigen::Vector3d::Constant(radius), s);
  const OccupancyResult r = ComputeOccupancy(cloud, DensityOptions(s / 2, 3));
  const double truth = test::BallVolume(radius);
  PrintDensity("solid sphere R 0.1", cloud.size(), r, truth, truth);
  ExpectDensityConverges(r, truth, truth);
}

TEST(DensityOccupancy, SolidBox) {
  const Eigen::Vector3d edges(0.2, 0.1, 0.06);
  const double s = 0.004;
  GaussianCloud cloud = test::DensityLattice([](const Eigen::Vector3d&) { return true; }, edges / 2, s);
  ASSERT_EQ(cloud.size(), 50u * 25u * 15u);
  // Off the voxel lattice: faces through voxel centres would sit exactly at the threshold.
  for (auto& p : cloud) p.x += 0.00037f, p.y += 0.00071f, p.z += 0.00053f;
  const OccupancyResult r = ComputeOccupancy(cloud, DensityOptions(s / 2, 3));
  const double truth = edges.prod();
  PrintDensity("box 0.2 x 0.1 x 0.06", cloud.size(), r, truth, truth);
  ExpectDensityConverges(r, truth, truth);
}

TEST(DensityOccupancy, HollowShellEnclosesItsCavity) {
  const double r_in = 0.07, r_out = 0.1, s = 0.004;
  const GaussianCloud cloud = test::DensityLattice(
      [&](const Eigen::Vector3d& c) { return c.norm() < r_out && c.norm() >= r_in; }, Eigen::Vector3d::Constant(r_out), s);
  const OccupancyResult r = ComputeOccupancy(cloud, DensityOptions(s / 2, 3));
  const double shell = test::BallVolume(r_out) - test::BallVolume(r_in), enclosed = test::BallVolume(r_out);
  PrintDensity("hollow shell 0.07-0.1", cloud.size(), r, shell, enclosed);
  ExpectDensityConverges(r, shell, enclosed);
}

// The summed field sum_i alpha_i exp(-d_i^2 / 2) (each sigma widened to half a voxel, each
// term cut at the truncation) at every voxel centre of a tiny grid, by brute force over all
// Gaussians, against SummedDensityAt and against the occupied voxel count.
TEST(DensityOccupancy, SummedFieldMatchesASlowReference) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0), u01(0.0, 1.0);
  GaussianCloud cloud;
  std::vector<Eigen::Quaterniond> rotations;
  std::vector<Eigen::Vector3d> sigmas;
  const double h = 0.004;
  for (int i = 0; i < 30; ++i) {
    Eigen::Quaterniond q(u(rng), u(rng), u(rng), u(rng));
    q.normalize();
    Eigen::Vector3d sigma(std::exp(std::log(0.002) + u01(rng) * std::log(6.0)), std::exp(std::log(0.002) + u01(rng) * std::log(6.0)),
                          i % 3 == 0 ? 1e-4 : 0.004);  // a third flat (widened), some thin-ish
    GaussianPoint p = test::Isotropic(0.03 * Eigen::Vector3d(u(rng), u(rng), u(rng)), 0.01, 0.1 + 0.9 * u01(rng));
    SetActivated(p, ActivatedOpacity(p), sigma.cast<float>(), q.cast<float>());
    // What the cloud holds after the float round trip is the reference's input.
    rotations.push_back(UnitRotation(p).cast<double>());
    sigmas.push_back(ActivatedScales(p).cast<double>());
    cloud.push_back(p);
  }
  OccupancyOptions options = DensityOptions(h, 1);
  std::vector<Eigen::Vector3i> voxels;
  std::vector<double> reference;
  const int n = 18;  // voxels -n..n per axis: +-0.072 m, beyond every truncation box
  for (int i = -n; i <= n; ++i)
    for (int j = -n; j <= n; ++j)
      for (int k = -n; k <= n; ++k) {
        voxels.emplace_back(i, j, k);
        const Eigen::Vector3d x = h * Eigen::Vector3d(i, j, k);
        double sum = 0.0;
        for (std::size_t g = 0; g < cloud.size(); ++g) {
          const Eigen::Vector3d sigma = sigmas[g].cwiseMax(0.5 * h);
          const Eigen::Vector3d local = rotations[g].toRotationMatrix().transpose() *
                                        (x - Eigen::Vector3d(cloud[g].x, cloud[g].y, cloud[g].z));
          const double d2 = local.cwiseQuotient(sigma).squaredNorm();
          if (d2 <= options.density_truncation_k * options.density_truncation_k)
            sum += ActivatedOpacity(cloud[g]) * std::exp(-0.5 * d2);
        }
        reference.push_back(sum);
      }
  const std::vector<double> field = SummedDensityAt(cloud, options, h, voxels);
  ASSERT_EQ(field.size(), reference.size());
  double max_error = 0.0, max_value = 0.0;
  std::size_t above = 0, near_threshold = 0;
  for (std::size_t v = 0; v < field.size(); ++v) {
    max_error = std::max(max_error, std::abs(field[v] - reference[v]));
    max_value = std::max(max_value, reference[v]);
    if (reference[v] >= options.density_threshold) ++above;
    if (std::abs(reference[v] - options.density_threshold) < 1e-5) ++near_threshold;
  }
  std::printf("summed field: %zu voxels, max %.4g, max |field - reference| %.3g, %zu at or above 0.5\n", field.size(),
              max_value, max_error, above);
  EXPECT_GT(max_value, 1.0);  // Gaussians overlap
  EXPECT_GT(above, 50u);
  EXPECT_LT(max_error, 1e-5);
  const OccupancyResult r = ComputeOccupancy(cloud, options);
  EXPECT_NEAR(static_cast<double>(r.levels.back().occupied_voxels), static_cast<double>(above),
              static_cast<double>(near_threshold));
  EXPECT_EQ(r.levels.back().thin_count, 10u);  // the flat third, widened to half a voxel
}

// Semi-transparent Gaussians that only together are opaque: a sheet of overlapping
// opacity-0.3 Gaussians is occupied in density mode, a lone one is not.
TEST(DensityOccupancy, SumsSemiTransparentLayersAndDropsLoneFloaters) {
  GaussianCloud sheet;
  for (int i = -20; i <= 20; ++i)
    for (int j = -20; j <= 20; ++j) sheet.push_back(test::Isotropic({0.002 * i, 0.002 * j, 0.0}, 0.002, 0.3));
  const std::size_t sheet_size = sheet.size();
  sheet.push_back(test::Isotropic({0.2, 0.2, 0.2}, 0.002, 0.3));  // a lone floater
  OccupancyOptions options = DensityOptions(0.001, 1);
  const OccupancyResult r = ComputeOccupancy(sheet, options);
  // The sheet sums to 0.3 x 2 pi (sigma / spacing)^2 = 1.9 on its plane; its 0.5 level is a slab
  // 2 sigma sqrt(2 ln(1.9 / 0.5)) = 6.5 mm thick over 0.082 m x 0.082 m.
  const double slab = 0.082 * 0.082 * 2 * 0.002 * std::sqrt(2 * std::log(0.3 * 2 * std::numbers::pi / 0.5));
  std::printf("semi-transparent sheet of %zu: occupied %.4g (slab %.4g)\n", sheet_size,
              r.levels.back().occupied_volume_m3, slab);
  EXPECT_LT(RelErr(r.levels.back().occupied_volume_m3, slab), 0.1);
  const std::vector<double> floater = SummedDensityAt(sheet, options, 0.001, {Eigen::Vector3i(200, 200, 200)});
  EXPECT_NEAR(floater[0], 0.3, 1e-6);  // below the threshold: not occupied
}

TEST(DensityOccupancy, OptionsAndNames) {
  OccupancyMode mode = OccupancyMode::kEllipsoid;
  EXPECT_TRUE(ParseOccupancyMode("density", &mode));
  EXPECT_EQ(mode, OccupancyMode::kDensity);
  EXPECT_STREQ(OccupancyModeName(mode), "density");
  EXPECT_TRUE(ParseOccupancyMode("ellipsoid", &mode));
  EXPECT_EQ(mode, OccupancyMode::kEllipsoid);
  EXPECT_FALSE(ParseOccupancyMode("sum", &mode));
  OccupancyOptions options = DensityOptions(0.01, 1);
  options.density_threshold = 0.0;
  EXPECT_FALSE(options.Check());
  options.density_threshold = 0.5;
  options.density_truncation_k = 0.5;
  EXPECT_FALSE(options.Check());
  options.density_truncation_k = 3.0;
  EXPECT_TRUE(options.Check());
}

}  // namespace
}  // namespace pugs::volume
