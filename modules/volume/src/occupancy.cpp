// The only TU that instantiates OpenVDB templates (about 2 min and 2.4 GB to compile, deps.md
// section 5): everything behind the non-template facade of occupancy.h.
#include "pugs/volume/occupancy.h"

#include <openvdb/io/File.h>
#include <openvdb/openvdb.h>
#include <openvdb/tools/LevelSetMeasure.h>
#include <openvdb/tools/Morphology.h>
#include <openvdb/tools/ParticlesToLevelSet.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <map>
#include <optional>
#include <sstream>

#include "pugs/core/atomic_file.h"
#include "pugs/core/error.h"
#include "pugs/core/log.h"
#include "pugs/core/options.h"

namespace pugs::volume {

bool OccupancyOptions::Check() const {
  PUGS_CHECK_OPTION_GT(sigma_k, 0.0);
  PUGS_CHECK_OPTION_LE(sigma_k, 5.0);
  PUGS_CHECK_OPTION_GE(voxel_size, 0.0);
  PUGS_CHECK_OPTION_GE(closing_distance, 0.0);
  PUGS_CHECK_OPTION_GE(convergence_levels, 1);
  PUGS_CHECK_OPTION_LE(convergence_levels, 8);
  PUGS_CHECK_OPTION_GT(max_memory_mb, 0.0);
  PUGS_CHECK_OPTION_GE(refine_tolerance, 0.0);
  PUGS_CHECK_OPTION(std::isfinite(refine_tolerance), "refine_tolerance must be finite");
  PUGS_CHECK_OPTION_GT(refine_max_memory_mb, 0.0);
  PUGS_CHECK_OPTION_GE(refine_max_halvings, 0);
  PUGS_CHECK_OPTION_LE(refine_max_halvings, 16);
  PUGS_CHECK_OPTION_GE(min_semi_axis_voxels, 0.0);
  PUGS_CHECK_OPTION_LE(min_semi_axis_voxels, 2.0);
  PUGS_CHECK_OPTION(std::isfinite(voxel_size) && std::isfinite(closing_distance), "sizes must be finite");
  PUGS_CHECK_OPTION(cap_up_axis >= -1 && cap_up_axis <= 2, "cap_up_axis must be -1 (none), 0, 1 or 2");
  PUGS_CHECK_OPTION(support_axis >= -1 && support_axis <= 2, "support_axis must be -1 (none), 0, 1 or 2");
  PUGS_CHECK_OPTION(std::isfinite(support_offset), "support_offset must be finite");
  PUGS_CHECK_OPTION_GT(density_threshold, 0.0);
  PUGS_CHECK_OPTION(std::isfinite(density_threshold), "density_threshold must be finite");
  PUGS_CHECK_OPTION_GE(density_truncation_k, 1.0);
  PUGS_CHECK_OPTION_LE(density_truncation_k, 6.0);
  return true;
}

bool ParseOccupancyMode(const std::string& text, OccupancyMode* mode) {
  if (text == "ellipsoid") *mode = OccupancyMode::kEllipsoid;
  else if (text == "density") *mode = OccupancyMode::kDensity;
  else return false;
  return true;
}

const char* OccupancyModeName(OccupancyMode mode) {
  return mode == OccupancyMode::kDensity ? "density" : "ellipsoid";
}

bool ParseCapDirection(const std::string& text, OccupancyOptions* options) {
  if (text.empty() || text == "none") {
    options->cap_up_axis = -1;
    options->cap_up_negative = false;
    return true;
  }
  std::string t = text;
  bool negative = false;
  if (t[0] == '+' || t[0] == '-') {
    negative = t[0] == '-';
    t = t.substr(1);
  }
  if (t.size() != 1 || t[0] < 'x' || t[0] > 'z') return false;
  options->cap_up_axis = t[0] - 'x';
  options->cap_up_negative = negative;
  return true;
}

bool ParseSupportDirection(const std::string& text, OccupancyOptions* options) {
  OccupancyOptions parsed;
  if (!ParseCapDirection(text, &parsed)) return false;
  options->support_axis = parsed.cap_up_axis;
  options->support_negative = parsed.cap_up_negative;
  return true;
}

std::string DirectionName(int axis, bool negative) {
  return std::string(negative ? "-" : "+") + char('x' + axis);
}

namespace {

std::vector<double> SigmaRadii(const GaussianCloud& cloud, double sigma_k) {
  if (cloud.empty()) throw DataError("occupancy: no Gaussians to rasterise");
  std::vector<double> radii;
  radii.reserve(cloud.size());
  for (const auto& p : cloud) radii.push_back(sigma_k * ActivatedScales(p).maxCoeff());
  return radii;
}

double Median(std::vector<double> values) {
  auto mid = values.begin() + values.size() / 2;
  std::nth_element(values.begin(), mid, values.end());
  return *mid;
}

/// One Gaussian's k-sigma ellipsoid with every semi-axis at least half a voxel, so that flat
/// (surface) Gaussians still leave a gap-free layer of voxel centres.
struct VoxelEllipsoid {
  Eigen::Vector3d centre;
  Eigen::Matrix3d unit_from_world;  // diag(1/a) R^T: inside iff |M (x - c)| <= 1
  Eigen::Vector3d half_extent;      // world axis-aligned bounding box half size
  bool too_small = false;           // k-sigma radius below half a voxel
  bool thin = false;                // some axis widened
};

VoxelEllipsoid MakeEllipsoid(const GaussianPoint& p, double sigma_k, double voxel_size, double min_semi_axis) {
  VoxelEllipsoid e;
  e.centre = Eigen::Vector3d(p.x, p.y, p.z);
  const Eigen::Matrix3d rotation = UnitRotation(p).toRotationMatrix().cast<double>();
  Eigen::Vector3d axes = sigma_k * ActivatedScales(p).cast<double>();
  const double half_voxel = 0.5 * voxel_size;
  e.too_small = axes.maxCoeff() < half_voxel;
  e.thin = !e.too_small && axes.minCoeff() < min_semi_axis;
  axes = axes.cwiseMax(std::max(min_semi_axis, 1e-3 * voxel_size));
  e.unit_from_world = axes.cwiseInverse().asDiagonal() * rotation.transpose();
  for (int j = 0; j < 3; ++j) e.half_extent[j] = (rotation.row(j).transpose().cwiseProduct(axes)).norm();
  return e;
}

/// One Gaussian of the summed density (density mode): alpha exp(-|M (x - c)|^2 / 2) within
/// the truncation, every sigma at least min_sigma (peak kept).
struct DensityGaussian {
  Eigen::Vector3d centre;
  Eigen::Matrix3d sigma_from_world;  // diag(1/sigma) R^T: Mahalanobis distance = |M (x - c)|
  Eigen::Vector3d half_extent;       // world box half size of the truncation ellipsoid
  double alpha = 0.0;
  double truncation_sq = 0.0;
  bool too_small = false;            // largest sigma widened (a voxel-sized blob)
  bool thin = false;                 // some, not all, axes widened
};

DensityGaussian MakeDensityGaussian(const GaussianPoint& p, double truncation_k, double min_sigma) {
  DensityGaussian g;
  g.centre = Eigen::Vector3d(p.x, p.y, p.z);
  const Eigen::Matrix3d rotation = UnitRotation(p).toRotationMatrix().cast<double>();
  Eigen::Vector3d sigma = ActivatedScales(p).cast<double>();
  g.too_small = sigma.maxCoeff() < min_sigma;
  g.thin = !g.too_small && sigma.minCoeff() < min_sigma;
  sigma = sigma.cwiseMax(std::max(min_sigma, 1e-12));
  g.sigma_from_world = sigma.cwiseInverse().asDiagonal() * rotation.transpose();
  for (int j = 0; j < 3; ++j)
    g.half_extent[j] = truncation_k * (rotation.row(j).transpose().cwiseProduct(sigma)).norm();
  g.alpha = ActivatedOpacity(p);
  g.truncation_sq = truncation_k * truncation_k;
  return g;
}

struct IndexBox {
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e300), hi = Eigen::Vector3d::Constant(-1e300);
};

// Calls visit(ijk, offset) for every voxel whose centre (ijk * voxel_size) lies in the axis-aligned
// box centre +- half_extent, with offset = that centre - `centre`: the one voxel walk both
// occupancy modes rasterise a Gaussian with.
template <typename Visit>
void ForEachVoxelCentreInBox(const Eigen::Vector3d& centre, const Eigen::Vector3d& half_extent, double voxel_size,
                             Visit&& visit) {
  Eigen::Vector3i lo, hi;
  for (int j = 0; j < 3; ++j) {
    lo[j] = static_cast<int>(std::ceil((centre[j] - half_extent[j]) / voxel_size));
    hi[j] = static_cast<int>(std::floor((centre[j] + half_extent[j]) / voxel_size));
  }
  for (int i = lo[0]; i <= hi[0]; ++i)
    for (int j = lo[1]; j <= hi[1]; ++j)
      for (int k = lo[2]; k <= hi[2]; ++k) visit(openvdb::Coord(i, j, k), Eigen::Vector3d(i, j, k) * voxel_size - centre);
}

IndexBox WorldBounds(const GaussianCloud& cloud, double sigma_k, double voxel_size, double min_semi_axis = 0.5) {
  IndexBox box;
  for (const auto& p : cloud) {
    const VoxelEllipsoid e = MakeEllipsoid(p, sigma_k, voxel_size, min_semi_axis * voxel_size);
    box.lo = box.lo.cwiseMin(e.centre - e.half_extent);
    box.hi = box.hi.cwiseMax(e.centre + e.half_extent);
  }
  return box;
}

IndexBox WorldBounds(const GaussianCloud& cloud, const OccupancyOptions& options, double voxel_size) {
  if (options.mode == OccupancyMode::kEllipsoid)
    return WorldBounds(cloud, options.sigma_k, voxel_size, options.min_semi_axis_voxels);
  IndexBox box;
  for (const auto& p : cloud) {
    const DensityGaussian g =
        MakeDensityGaussian(p, options.density_truncation_k, options.min_semi_axis_voxels * voxel_size);
    box.lo = box.lo.cwiseMin(g.centre - g.half_extent);
    box.hi = box.hi.cwiseMax(g.centre + g.half_extent);
  }
  return box;
}

// Dense flood-fill grid: 1 byte state + 4 byte stack entry per voxel at worst, plus three
// sparse VDB grids (bounded by about 1 bit per voxel each, with node overhead); density
// mode adds the float field (4 bytes per voxel at worst).
constexpr double kBytesPerVoxel = 6.0;
constexpr double kDensityBytesPerVoxel = 4.0;

double MemoryMb(const IndexBox& box, double voxel_size, int closing_iterations, int dims[3],
                double bytes_per_voxel = kBytesPerVoxel) {
  double voxels = 1.0;
  for (int j = 0; j < 3; ++j) {
    const double n = std::ceil((box.hi[j] - box.lo[j]) / voxel_size) + 1 + 2.0 * (closing_iterations + 2);
    if (dims) dims[j] = n > 2e9 ? 2000000000 : static_cast<int>(n);
    voxels *= n;
  }
  return voxels * bytes_per_voxel / (1024.0 * 1024.0);
}

int ClosingIterations(double closing_distance, double voxel_size) {
  return std::max(1, static_cast<int>(std::lround(closing_distance / voxel_size)));
}

double LevelMemoryMb(const GaussianCloud& cloud, const OccupancyOptions& options, double voxel_size,
                     double closing_distance, int dims[3]) {
  const double bytes = kBytesPerVoxel + (options.mode == OccupancyMode::kDensity ? kDensityBytesPerVoxel : 0.0);
  const IndexBox box = WorldBounds(cloud, options, voxel_size);
  return MemoryMb(box, voxel_size, ClosingIterations(closing_distance, voxel_size), dims, bytes);
}

void CheckMemory(const GaussianCloud& cloud, const OccupancyOptions& options, double voxel_size,
                 double closing_distance, double* memory_mb, int dims[3]) {
  *memory_mb = LevelMemoryMb(cloud, options, voxel_size, closing_distance, dims);
  if (*memory_mb <= options.max_memory_mb) return;
  // Smallest voxel size that fits: grow by 2% steps from the cube-root estimate.
  double fit = voxel_size * std::cbrt(*memory_mb / options.max_memory_mb);
  for (int i = 0; i < 200; ++i, fit *= 1.02)
    if (LevelMemoryMb(cloud, options, fit, closing_distance, nullptr) <= options.max_memory_mb) break;
  std::ostringstream msg;
  msg << "voxel size " << voxel_size << " m needs about " << std::lround(*memory_mb) << " MiB (" << dims[0] << " x "
      << dims[1] << " x " << dims[2] << " voxels), more than the cap of " << options.max_memory_mb
      << " MiB; use a voxel size of at least " << fit << " m or raise the memory cap";
  throw OptionError(msg.str());
}

using Coord = openvdb::Coord;

struct LevelGrids {
  openvdb::BoolGrid::Ptr occupied, closed, enclosed, capped;
  openvdb::FloatGrid::Ptr density;  // density mode only
};

// Density mode: sum_i alpha_i exp(-d_i^2 / 2) at the voxel centres within each Gaussian's
// truncation ellipsoid (float accumulation; voxel (i, j, k) at (i, j, k) h).
openvdb::FloatGrid::Ptr RasteriseDensity(const GaussianCloud& cloud, const OccupancyOptions& options,
                                         double voxel_size, std::size_t* too_small, std::size_t* thin) {
  auto density = openvdb::FloatGrid::create(0.0f);
  density->setTransform(openvdb::math::Transform::createLinearTransform(voxel_size));
  auto accessor = density->getAccessor();
  for (const auto& p : cloud) {
    const DensityGaussian g =
        MakeDensityGaussian(p, options.density_truncation_k, options.min_semi_axis_voxels * voxel_size);
    if (too_small && g.too_small) ++*too_small;
    if (thin && g.thin) ++*thin;
    if (!(g.alpha > 0.0)) continue;
    ForEachVoxelCentreInBox(g.centre, g.half_extent, voxel_size, [&](const Coord& ijk, const Eigen::Vector3d& offset) {
      const double d2 = (g.sigma_from_world * offset).squaredNorm();
      if (d2 > g.truncation_sq) return;
      accessor.setValue(ijk, accessor.getValue(ijk) + static_cast<float>(g.alpha * std::exp(-0.5 * d2)));
    });
  }
  return density;
}

// kUnseen: empty, reached by the exterior flood fill, but not seen free (inside, like kFree).
enum : std::uint8_t {
  kFree = 0,
  kShell = 1,
  kExterior = 2,
  kCavity = 3,
  kSliceEnclosed = 4,
  kSupport = 5,
  kUnseen = 6
};

// Capping (OccupancyOptions::cap_up_axis): exterior voxels enclosed within their slice normal
// to the up axis (2-D flood fill from the slice border, 4-neighbours) that have shell or
// inside below them in their column become kCavity. `n` = dims, `index` as in RasteriseLevel.
void CapOpenCavities(std::vector<std::uint8_t>& state, const std::int64_t n[3], int axis, bool up_negative) {
  const int b = (axis + 1) % 3, c = (axis + 2) % 3;
  auto index = [&](std::int64_t i, std::int64_t j, std::int64_t k) {
    std::int64_t v[3];
    v[axis] = i;
    v[b] = j;
    v[c] = k;
    return (v[0] * n[1] + v[1]) * n[2] + v[2];
  };
  const std::int64_t nb = n[b], nc = n[c];
  std::vector<std::uint8_t> reached(static_cast<std::size_t>(nb * nc));
  std::vector<std::int64_t> stack;
  for (std::int64_t i = 0; i < n[axis]; ++i) {
    std::fill(reached.begin(), reached.end(), 0);
    auto push = [&](std::int64_t j, std::int64_t k) {
      const std::int64_t cell = j * nc + k;
      if (reached[cell] || state[index(i, j, k)] != kExterior) return;
      reached[cell] = 1;
      stack.push_back(cell);
    };
    for (std::int64_t j = 0; j < nb; ++j) {
      push(j, 0);
      push(j, nc - 1);
    }
    for (std::int64_t k = 0; k < nc; ++k) {
      push(0, k);
      push(nb - 1, k);
    }
    while (!stack.empty()) {
      const std::int64_t cell = stack.back();
      stack.pop_back();
      const std::int64_t j = cell / nc, k = cell % nc;
      if (j > 0) push(j - 1, k);
      if (j + 1 < nb) push(j + 1, k);
      if (k > 0) push(j, k - 1);
      if (k + 1 < nc) push(j, k + 1);
    }
    for (std::int64_t j = 0; j < nb; ++j)
      for (std::int64_t k = 0; k < nc; ++k)
        if (!reached[j * nc + k] && state[index(i, j, k)] == kExterior) state[index(i, j, k)] = kSliceEnclosed;
  }
  // Keep only what has the object below it: a bowl, not a through hole.
  for (std::int64_t j = 0; j < nb; ++j)
    for (std::int64_t k = 0; k < nc; ++k) {
      bool object_below = false;
      for (std::int64_t step = 0; step < n[axis]; ++step) {
        const std::int64_t i = up_negative ? n[axis] - 1 - step : step;
        std::uint8_t& v = state[index(i, j, k)];
        if (v == kShell || v == kFree || v == kUnseen) object_below = true;
        if (v == kSliceEnclosed) v = object_below ? kCavity : kExterior;
      }
    }
}

OccupancyLevel RasteriseLevel(const GaussianCloud& cloud, const OccupancyOptions& options, double voxel_size,
                              double closing_distance, bool keep_enclosed, LevelGrids* grids,
                              const SeenFree& seen_free) {
  TicToc timer;
  OccupancyLevel level;
  level.voxel_size = voxel_size;
  level.closing_iterations = ClosingIterations(closing_distance, voxel_size);
  CheckMemory(cloud, options, voxel_size, closing_distance, &level.memory_mb, level.dims);

  // Voxel (i, j, k) has its centre at (i, j, k) * voxel_size.
  const auto transform = openvdb::math::Transform::createLinearTransform(voxel_size);
  auto occupied = openvdb::BoolGrid::create(false);
  occupied->setTransform(transform);
  openvdb::FloatGrid::Ptr density;
  if (options.mode == OccupancyMode::kDensity) {
    density = RasteriseDensity(cloud, options, voxel_size, &level.too_small_count, &level.thin_count);
    auto accessor = occupied->getAccessor();
    const float threshold = static_cast<float>(options.density_threshold);
    for (auto it = density->cbeginValueOn(); it; ++it)
      if (it.isVoxelValue() && *it >= threshold) accessor.setValueOn(it.getCoord(), true);
  } else {
    auto accessor = occupied->getAccessor();
    for (const auto& p : cloud) {
      const VoxelEllipsoid e = MakeEllipsoid(p, options.sigma_k, voxel_size, options.min_semi_axis_voxels * voxel_size);
      if (e.too_small) ++level.too_small_count;
      if (e.thin) ++level.thin_count;
      // The voxel holding the centre is always set: a sub-voxel Gaussian still occupies it.
      accessor.setValueOn(Coord(static_cast<int>(std::lround(e.centre[0] / voxel_size)),
                                static_cast<int>(std::lround(e.centre[1] / voxel_size)),
                                static_cast<int>(std::lround(e.centre[2] / voxel_size))),
                          true);
      if (e.too_small) continue;
      ForEachVoxelCentreInBox(e.centre, e.half_extent, voxel_size, [&](const Coord& ijk, const Eigen::Vector3d& offset) {
        if ((e.unit_from_world * offset).squaredNorm() <= 1.0) accessor.setValueOn(ijk, true);
      });
    }
  }
  level.occupied_voxels = occupied->activeVoxelCount();

  // The closed shell: dilate, then erode (a morphological closing). It is reported, but the
  // enclosed volume cannot use it: closing never fills a pinhole in a one-voxel-thick sheet
  // (a ball touching the sheet from one side still fits through it).
  openvdb::BoolGrid::Ptr dilated = occupied->deepCopy();
  openvdb::tools::dilateActiveValues(dilated->tree(), level.closing_iterations, openvdb::tools::NN_FACE,
                                     openvdb::tools::IGNORE_TILES);
  openvdb::BoolGrid::Ptr closed = dilated->deepCopy();
  openvdb::tools::erodeActiveValues(closed->tree(), level.closing_iterations, openvdb::tools::NN_FACE,
                                    openvdb::tools::IGNORE_TILES);
  closed->tree().prune();
  level.closed_voxels = closed->activeVoxelCount();

  // Enclosed: flood-fill the exterior (face neighbours) around the *dilated* shell, whose
  // gaps are bridged, then give the exterior back what the dilation took: erode the rest by
  // the same radius. This is the closing of the filled shape. The dense copy is padded by one
  // free voxel per side, so the grid boundary is outside and connected.
  openvdb::CoordBBox bbox = dilated->evalActiveVoxelBoundingBox();
  bbox.expand(1);
  const Coord origin = bbox.min();
  const Coord extent = bbox.dim();
  const std::int64_t nx = extent.x(), ny = extent.y(), nz = extent.z();
  const std::int64_t total = nx * ny * nz;
  if (total >= (std::int64_t(1) << 32)) throw OptionError("occupancy: grid too large for the flood fill");
  std::vector<std::uint8_t> state(static_cast<std::size_t>(total), kFree);
  auto index = [&](std::int64_t x, std::int64_t y, std::int64_t z) { return (x * ny + y) * nz + z; };
  for (auto it = dilated->cbeginValueOn(); it; ++it) {
    const openvdb::CoordBBox b = it.getBoundingBox();  // one voxel, or a whole tile
    for (int x = b.min().x(); x <= b.max().x(); ++x)
      for (int y = b.min().y(); y <= b.max().y(); ++y)
        for (int z = b.min().z(); z <= b.max().z(); ++z)
          state[index(x - origin.x(), y - origin.y(), z - origin.z())] = kShell;
  }
  dilated.reset();
  // The support: every voxel whose centre lies beyond the plane (index range [lo, hi] along its
  // axis) is a wall. The flood fill then starts from every free voxel of the padded boundary,
  // since a corner may lie beyond the plane.
  const bool support = options.support_axis >= 0;
  std::int64_t support_lo = 0, support_hi = -1;  // dense indices along the axis beyond the plane
  if (support) {
    const int a = options.support_axis;
    const std::int64_t n_axis = a == 0 ? nx : (a == 1 ? ny : nz);
    // Centre of dense index d: (origin[a] + d) * voxel_size; the object side keeps centres on
    // or above the plane (below for a negative support).
    // Clamped so that a plane far outside the grid cannot overflow the integer conversions.
    const double plane =
        std::clamp(options.support_offset / voxel_size - origin[a], -2.0, double(n_axis) + 2.0);
    if (!options.support_negative) {
      support_lo = 0;
      support_hi = std::min<std::int64_t>(n_axis - 1, static_cast<std::int64_t>(std::ceil(plane)) - 1);
    } else {
      support_lo = std::max<std::int64_t>(0, static_cast<std::int64_t>(std::floor(plane)) + 1);
      support_hi = n_axis - 1;
    }
    for (std::int64_t x = 0; x < nx; ++x)
      for (std::int64_t y = 0; y < ny; ++y)
        for (std::int64_t z = 0; z < nz; ++z) {
          const std::int64_t d = a == 0 ? x : (a == 1 ? y : z);
          if (d >= support_lo && d <= support_hi) state[index(x, y, z)] = kSupport;
        }
  }
  std::vector<std::uint32_t> stack;
  // An empty voxel joins the exterior only if it is seen free (when there is a predicate);
  // otherwise it is marked once and stays inside.
  auto enter = [&](std::int64_t w) {
    if (state[w] != kFree) return;
    if (seen_free) {
      const std::int64_t wz = w % nz, wy = (w / nz) % ny, wx = w / (ny * nz);
      const Eigen::Vector3d centre =
          voxel_size *
          Eigen::Vector3d(double(origin.x() + wx), double(origin.y() + wy), double(origin.z() + wz));
      if (!seen_free(centre)) {
        state[w] = kUnseen;
        ++level.unseen_voxels;
        return;
      }
    }
    state[w] = kExterior;
    stack.push_back(static_cast<std::uint32_t>(w));
  };
  for (std::int64_t x = 0; x < nx; ++x)
    for (std::int64_t y = 0; y < ny; ++y)
      for (std::int64_t z = 0; z < nz; ++z) {
        if (x != 0 && x != nx - 1 && y != 0 && y != ny - 1 && z != 0 && z != nz - 1) continue;
        enter(index(x, y, z));
      }
  while (!stack.empty()) {
    const std::int64_t v = stack.back();
    stack.pop_back();
    const std::int64_t z = v % nz, y = (v / nz) % ny, x = v / (ny * nz);
    if (x > 0) enter(v - ny * nz);
    if (x + 1 < nx) enter(v + ny * nz);
    if (y > 0) enter(v - nz);
    if (y + 1 < ny) enter(v + nz);
    if (z > 0) enter(v - 1);
    if (z + 1 < nz) enter(v + 1);
  }
  std::vector<std::uint32_t>().swap(stack);
  const bool capping = options.cap_up_axis >= 0;
  if (capping) {
    const std::int64_t n[3] = {nx, ny, nz};
    CapOpenCavities(state, n, options.cap_up_axis, options.cap_up_negative);
  }
  auto enclosed = openvdb::BoolGrid::create(false);
  enclosed->setTransform(transform);
  openvdb::BoolGrid::Ptr capped;
  if (capping) {
    capped = openvdb::BoolGrid::create(false);
    capped->setTransform(transform);
  }
  {
    auto accessor = enclosed->getAccessor();
    std::optional<openvdb::BoolGrid::Accessor> capped_accessor;
    if (capping) capped_accessor.emplace(capped->getAccessor());
    for (std::int64_t x = 0; x < nx; ++x)
      for (std::int64_t y = 0; y < ny; ++y)
        for (std::int64_t z = 0; z < nz; ++z) {
          const std::uint8_t v = state[index(x, y, z)];
          const Coord ijk(origin.x() + x, origin.y() + y, origin.z() + z);
          // The support is on during the erosion (so it does not eat the resting face) and
          // clipped off after it.
          if (v == kFree || v == kShell || v == kSupport || v == kUnseen) accessor.setValueOn(ijk, true);
          if (capping && v != kExterior) capped_accessor->setValueOn(ijk, true);
        }
  }
  std::vector<std::uint8_t>().swap(state);
  openvdb::tools::erodeActiveValues(enclosed->tree(), level.closing_iterations, openvdb::tools::NN_FACE,
                                    openvdb::tools::IGNORE_TILES);
  // Beyond the plane nothing counts: clip both grids to the object's side.
  auto clip_support = [&](openvdb::BoolGrid& grid) {
    if (!support) return;
    openvdb::CoordBBox keep(origin, origin + Coord(int(nx) - 1, int(ny) - 1, int(nz) - 1));
    const int a = options.support_axis;
    if (!options.support_negative)
      keep.min()[a] = std::max(keep.min()[a], origin[a] + int(support_hi) + 1);
    else
      keep.max()[a] = std::min(keep.max()[a], origin[a] + int(support_lo) - 1);
    if (keep.min()[a] > keep.max()[a]) {
      grid.clear();
      return;
    }
    grid.clip(keep);
  };
  clip_support(*enclosed);
  enclosed->tree().prune();
  level.enclosed_voxels = enclosed->activeVoxelCount();
  if (capping) {
    openvdb::tools::erodeActiveValues(capped->tree(), level.closing_iterations, openvdb::tools::NN_FACE,
                                      openvdb::tools::IGNORE_TILES);
    clip_support(*capped);
    capped->tree().prune();
    level.capped_voxels = capped->activeVoxelCount();
  }

  const double voxel_volume = voxel_size * voxel_size * voxel_size;
  level.occupied_volume_m3 = level.occupied_voxels * voxel_volume;
  level.closed_volume_m3 = level.closed_voxels * voxel_volume;
  level.enclosed_volume_m3 = level.enclosed_voxels * voxel_volume;
  level.capped_volume_m3 = level.capped_voxels * voxel_volume;

  if (keep_enclosed && grids) {
    grids->occupied = occupied;
    grids->closed = closed;
    grids->enclosed = enclosed;
    grids->capped = capped;
    grids->density = density;
  }
  level.seconds = timer.TocMs() / 1000.0;
  return level;
}

// The middle slice normal to each axis of the finest level, labelled for pictures.
std::vector<OccupancySlice> MakeSlices(const LevelGrids& grids, double voxel_size) {
  std::vector<OccupancySlice> slices;
  openvdb::CoordBBox box = grids.occupied->evalActiveVoxelBoundingBox();
  box.expand(grids.enclosed->evalActiveVoxelBoundingBox());
  if (grids.capped) box.expand(grids.capped->evalActiveVoxelBoundingBox());
  box.expand(2);
  const auto occupied = grids.occupied->getConstAccessor();
  const auto enclosed = grids.enclosed->getConstAccessor();
  std::optional<openvdb::BoolGrid::ConstAccessor> capped;
  if (grids.capped) capped.emplace(grids.capped->getConstAccessor());
  for (int axis = 0; axis < 3; ++axis) {
    const int a = axis == 0 ? 1 : 0, b = axis == 2 ? 1 : 2;  // the two other axes, in order
    OccupancySlice slice;
    slice.normal_axis = axis;
    const int middle = (box.min()[axis] + box.max()[axis]) / 2;
    slice.position_m = middle * voxel_size;
    slice.width = box.max()[a] - box.min()[a] + 1;
    slice.height = box.max()[b] - box.min()[b] + 1;
    slice.origin_m[0] = box.min()[a] * voxel_size;
    slice.origin_m[1] = box.min()[b] * voxel_size;
    slice.labels.resize(static_cast<std::size_t>(slice.width) * slice.height);
    for (int row = 0; row < slice.height; ++row)
      for (int col = 0; col < slice.width; ++col) {
        Coord ijk;
        ijk[axis] = middle;
        ijk[a] = box.min()[a] + col;
        ijk[b] = box.min()[b] + row;
        std::uint8_t label = 0;
        if (occupied.isValueOn(ijk)) label = 2;
        else if (enclosed.isValueOn(ijk)) label = 1;
        else if (capped && capped->isValueOn(ijk)) label = 3;
        slice.labels[static_cast<std::size_t>(row) * slice.width + col] = label;
      }
    slices.push_back(std::move(slice));
  }
  return slices;
}

// ParticlesToLevelSet wants a PosType; GaussianParticleList stays free of OpenVDB types.
struct VdbParticleList {
  using PosType = openvdb::Vec3R;
  const GaussianParticleList& list;
  std::size_t size() const { return list.size(); }
  void getPos(std::size_t n, PosType& xyz) const { list.getPos(n, xyz); }
  void getPosRad(std::size_t n, PosType& xyz, openvdb::Real& radius) const { list.getPosRad(n, xyz, radius); }
};

ParticleLevelSetVolume ParticleLevelSet(const GaussianCloud& cloud, double sigma_k, double voxel_size) {
  auto grid = openvdb::createLevelSet<openvdb::FloatGrid>(voxel_size, 3.0);
  openvdb::tools::ParticlesToLevelSet<openvdb::FloatGrid> raster(*grid);
  // Serial: in OpenVDB 10 the threaded path (grain size > 0) overwrites getMinCount() and
  // getMaxCount() with the last range's counts instead of summing them (Raster::operator()
  // assigns, join() sums only locally); measured 0 for 10 skipped particles.
  raster.setGrainSize(0);
  const GaussianParticleList particles(cloud, sigma_k);
  raster.rasterizeSpheres(VdbParticleList{particles});
  raster.finalize(true);
  ParticleLevelSetVolume out;
  out.voxel_size = voxel_size;
  out.volume_m3 = openvdb::tools::levelSetVolume(*grid);
  out.min_count = raster.getMinCount();
  out.max_count = raster.getMaxCount();
  return out;
}

}  // namespace

double MedianSigmaRadius(const GaussianCloud& cloud, double sigma_k) { return Median(SigmaRadii(cloud, sigma_k)); }

double AutoVoxelSize(const GaussianCloud& cloud, double sigma_k) { return 0.5 * MedianSigmaRadius(cloud, sigma_k); }

double EstimateOccupancyMemoryMb(const GaussianCloud& cloud, double sigma_k, double voxel_size,
                                 int closing_iterations, int dims[3]) {
  if (cloud.empty()) throw DataError("occupancy: no Gaussians to rasterise");
  return MemoryMb(WorldBounds(cloud, sigma_k, voxel_size), voxel_size, closing_iterations, dims);
}

OccupancyResult ComputeOccupancy(const GaussianCloud& cloud, const OccupancyOptions& options,
                                 const std::filesystem::path& vdb_path, const SeenFree& seen_free) {
  CheckOptions(options);
  if (cloud.empty()) throw DataError("occupancy: no Gaussians to rasterise (none is opaque?)");
  for (const auto& p : cloud)
    if (!IsFinite(p)) throw DataError("occupancy: a Gaussian has a non-finite position, scale or rotation");
  openvdb::initialize();
  OccupancyResult result;
  result.gaussian_count = cloud.size();
  result.mode = options.mode;
  if (options.mode == OccupancyMode::kDensity) {
    result.density_threshold = options.density_threshold;
    result.density_truncation_k = options.density_truncation_k;
  }
  result.sigma_k = options.sigma_k;
  result.voxel_size_automatic = options.voxel_size == 0.0;
  result.voxel_size = result.voxel_size_automatic ? AutoVoxelSize(cloud, options.sigma_k) : options.voxel_size;
  result.closing_automatic = options.closing_distance == 0.0;
  result.closing_distance =
      result.closing_automatic ? MedianSigmaRadius(cloud, options.sigma_k) : options.closing_distance;
  result.capped = options.cap_up_axis >= 0;
  result.cap_up_axis = options.cap_up_axis;
  result.cap_up_negative = options.cap_up_negative;
  result.support_axis = options.support_axis;
  result.support_negative = options.support_negative;
  result.support_offset = options.support_offset;
  result.free_space = static_cast<bool>(seen_free);
  if (!(result.voxel_size > 0.0) || !std::isfinite(result.voxel_size))
    throw DataError("occupancy: the automatic voxel size is not positive (all scales zero?)");

  // Refuse before any work if the finest level does not fit.
  {
    double memory_mb = 0.0;
    int dims[3];
    CheckMemory(cloud, options, result.voxel_size, result.closing_distance, &memory_mb, dims);
  }
  result.initial_voxel_size = result.voxel_size;
  // Levels by halvings e of the start size (h = start x 2^-e; e < 0 is coarser), each computed
  // once. The grids kept are those of the last level computed with keep = true: the finest.
  LevelGrids grids;
  std::map<int, OccupancyLevel> computed;
  auto level_at = [&](int e, bool keep) -> const OccupancyLevel& {
    auto it = computed.find(e);
    if (it != computed.end()) return it->second;
    const double h = result.initial_voxel_size * std::ldexp(1.0, -e);
    OccupancyLevel level =
        RasteriseLevel(cloud, options, h, result.closing_distance, keep, &grids, seen_free);
    LogVerbose("  voxel " + std::to_string(h) + " m: enclosed " + std::to_string(level.enclosed_volume_m3) +
               " m^3 in " + std::to_string(level.seconds) + " s");
    return computed.emplace(e, std::move(level)).first->second;
  };
  auto relative_change = [&](const OccupancyLevel& fine, const OccupancyLevel& coarse) {
    const auto headline = [&](const OccupancyLevel& level) {
      return result.capped ? level.capped_volume_m3 : level.enclosed_volume_m3;
    };
    return std::abs(headline(fine) - headline(coarse)) / std::max(headline(fine), std::numeric_limits<double>::min());
  };
  // Refinement never passes the hard cap either (RasteriseLevel would refuse the level).
  const double refine_budget_mb = std::min(options.refine_max_memory_mb, options.max_memory_mb);
  int finest = 0;
  if (result.voxel_size_automatic && options.refine_tolerance > 0.0) {
    level_at(0, true);
    while (true) {
      const OccupancyLevel& fine = level_at(finest, true);
      result.refine_change = relative_change(fine, level_at(finest - 1, false));
      if (result.refine_change <= options.refine_tolerance) {
        result.refine_stop = "converged";
        break;
      }
      if (finest >= options.refine_max_halvings) {
        result.refine_stop = "limit";
        break;
      }
      const double next = result.initial_voxel_size * std::ldexp(1.0, -(finest + 1));
      if (LevelMemoryMb(cloud, options, next, result.closing_distance, nullptr) > refine_budget_mb) {
        result.refine_stop = "memory";
        break;
      }
      ++finest;
    }
    result.refinements = finest;
    result.voxel_size = result.initial_voxel_size * std::ldexp(1.0, -finest);
  }
  level_at(finest, true);  // first, so that its grids are the ones kept
  for (int l = options.convergence_levels - 1; l >= 0; --l) result.levels.push_back(level_at(finest - l, false));
  if ((!result.voxel_size_automatic || options.refine_tolerance == 0.0) && result.levels.size() >= 2)
    result.refine_change = relative_change(result.levels.back(), result.levels[result.levels.size() - 2]);
  if (options.particle_level_set)
    result.particle_level_set = ParticleLevelSet(cloud, options.sigma_k, result.voxel_size);
  if (grids.occupied) result.slices = MakeSlices(grids, result.voxel_size);
  if (grids.enclosed) {
    openvdb::BoolGrid::Ptr inner = grids.enclosed->deepCopy();
    openvdb::tools::erodeActiveValues(inner->tree(), 1, openvdb::tools::NN_FACE, openvdb::tools::IGNORE_TILES);
    const auto inside = inner->getConstAccessor();
    // The enclosed voxels are kept on a stride that leaves at most about 2^21 of them.
    constexpr double kMaxEnclosedSamples = double(1 << 21);
    const double enclosed_count = static_cast<double>(grids.enclosed->activeVoxelCount());
    int stride = 1;
    while (enclosed_count / (double(stride) * stride * stride) > kMaxEnclosedSamples) ++stride;
    result.enclosed_voxel_stride = stride;
    result.enclosed_voxel_volume_m3 = std::pow(result.voxel_size * stride, 3);
    auto on_stride = [stride](int v) { return ((v % stride) + stride) % stride == 0; };
    for (auto it = grids.enclosed->cbeginValueOn(); it; ++it) {
      const openvdb::CoordBBox b = it.getBoundingBox();
      for (auto c = b.begin(); c; ++c) {
        const Coord ijk = *c;
        const Eigen::Vector3f centre(static_cast<float>(ijk.x() * result.voxel_size),
                                     static_cast<float>(ijk.y() * result.voxel_size),
                                     static_cast<float>(ijk.z() * result.voxel_size));
        if (!inside.isValueOn(ijk)) result.surface_voxels.push_back(centre);
        if (on_stride(ijk.x()) && on_stride(ijk.y()) && on_stride(ijk.z()))
          result.enclosed_voxels.push_back(centre);
      }
    }
  }
  if (!vdb_path.empty()) {
    openvdb::GridPtrVec to_write;
    const std::pair<const char*, openvdb::BoolGrid::Ptr> named[] = {{"occupied", grids.occupied},
                                                                     {"closed", grids.closed},
                                                                     {"enclosed", grids.enclosed},
                                                                     {"enclosed_capped", grids.capped}};
    for (const auto& [name, grid] : named) {
      if (!grid) continue;
      grid->setName(name);
      grid->insertMeta("pugs_sigma_k", openvdb::DoubleMetadata(options.sigma_k));
      grid->insertMeta("pugs_closing_distance_m", openvdb::DoubleMetadata(result.closing_distance));
      grid->insertMeta("pugs_units", openvdb::StringMetadata("metres"));
      to_write.push_back(grid);
    }
    if (grids.density) {
      grids.density->setName("density");
      grids.density->setGridClass(openvdb::GRID_FOG_VOLUME);
      grids.density->insertMeta("pugs_density_threshold", openvdb::DoubleMetadata(options.density_threshold));
      grids.density->insertMeta("pugs_density_truncation_k", openvdb::DoubleMetadata(options.density_truncation_k));
      grids.density->insertMeta("pugs_units", openvdb::StringMetadata("metres"));
      to_write.push_back(grids.density);
    }
    WriteFileAtomically(vdb_path, [&](const std::filesystem::path& tmp) {
      openvdb::io::File file(tmp.string());
      file.write(to_write);
      file.close();
    });
  }
  return result;
}

std::vector<double> SummedDensityAt(const GaussianCloud& cloud, const OccupancyOptions& options, double voxel_size,
                                    const std::vector<Eigen::Vector3i>& voxels) {
  CheckOptions(options);
  if (!(voxel_size > 0.0)) throw OptionError("SummedDensityAt: the voxel size must be positive");
  openvdb::initialize();
  const auto density = RasteriseDensity(cloud, options, voxel_size, nullptr, nullptr);
  const auto accessor = density->getConstAccessor();
  std::vector<double> values;
  values.reserve(voxels.size());
  for (const auto& v : voxels) values.push_back(accessor.getValue(Coord(v[0], v[1], v[2])));
  return values;
}

namespace {

openvdb::BoolGrid::Ptr ReadBoolGrid(const std::filesystem::path& path, const std::string& grid_name) {
  openvdb::initialize();
  try {
    openvdb::io::File file(path.string());
    file.open();
    if (!file.hasGrid(grid_name)) throw DataError(path, "no grid named \"" + grid_name + "\"");
    auto grid = openvdb::gridPtrCast<openvdb::BoolGrid>(file.readGrid(grid_name));
    file.close();
    if (!grid) throw DataError(path, "grid \"" + grid_name + "\" is not a BoolGrid");
    return grid;
  } catch (const openvdb::Exception& e) {
    throw DataError(path, std::string("cannot read: ") + e.what());
  }
}

}  // namespace

std::vector<Eigen::Vector3d> ReadVdbGridVoxelCentres(const std::filesystem::path& path, const std::string& grid_name,
                                                     int stride) {
  if (stride < 1) throw OptionError("ReadVdbGridVoxelCentres: stride must be at least 1");
  const auto grid = ReadBoolGrid(path, grid_name);
  const double h = grid->voxelSize()[0];
  auto multiple = [stride](int v) { return ((v % stride) + stride) % stride == 0; };
  std::vector<Eigen::Vector3d> centres;
  for (auto it = grid->cbeginValueOn(); it; ++it) {
    const openvdb::CoordBBox b = it.getBoundingBox();
    for (int x = b.min().x(); x <= b.max().x(); ++x)
      for (int y = b.min().y(); y <= b.max().y(); ++y)
        for (int z = b.min().z(); z <= b.max().z(); ++z)
          if (multiple(x) && multiple(y) && multiple(z)) centres.emplace_back(h * x, h * y, h * z);
  }
  return centres;
}

VdbGridSummary ReadVdbGridSummary(const std::filesystem::path& path, const std::string& grid_name) {
  const auto grid = ReadBoolGrid(path, grid_name);
  return {static_cast<std::size_t>(grid->activeVoxelCount()), grid->voxelSize()[0]};
}

}  // namespace pugs::volume
