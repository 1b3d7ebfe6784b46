// Exact nearest-triangle queries: closest point per Voronoi region, BVH vs brute force, parts
// of points near a shipped sample mesh.
#include <gtest/gtest.h>

#include <Eigen/QR>

#include <random>
#include <set>

#include "pugs/core/error.h"
#include "pugs/io/gaussian_io.h"
#include "pugs/io/mesh.h"

namespace pugs::io {
namespace {

using Points = std::vector<Eigen::Vector3d, Eigen::aligned_allocator<Eigen::Vector3d>>;

TEST(ClosestPointOnTriangle, EveryVoronoiRegion) {
  const Eigen::Vector3d a(0, 0, 0), b(1, 0, 0), c(0, 1, 0);
  auto q = [&](double x, double y, double z) { return ClosestPointOnTriangle({x, y, z}, a, b, c); };
  EXPECT_TRUE(q(0.2, 0.3, 5).isApprox(Eigen::Vector3d(0.2, 0.3, 0)));          // face
  EXPECT_TRUE(q(-1, -1, 0.5).isApprox(a));                                      // vertex a
  EXPECT_TRUE(q(2, -0.5, 0).isApprox(b));                                       // vertex b
  EXPECT_TRUE(q(-0.1, 3, -1).isApprox(c));                                      // vertex c
  EXPECT_TRUE(q(0.5, -2, 1).isApprox(Eigen::Vector3d(0.5, 0, 0)));              // edge ab
  EXPECT_TRUE(q(-3, 0.25, 0).isApprox(Eigen::Vector3d(0, 0.25, 0)));            // edge ac
  EXPECT_TRUE(q(1, 1, 0).isApprox(Eigen::Vector3d(0.5, 0.5, 0)));               // edge bc
  // Degenerate (collinear) triangle: nearest point of the segment.
  const Eigen::Vector3d d = ClosestPointOnTriangle({0.5, 1, 0}, a, b, Eigen::Vector3d(2, 0, 0));
  EXPECT_TRUE(d.isApprox(Eigen::Vector3d(0.5, 0, 0)));
}

TEST(ClosestPointOnTriangle, NoSampledPointOfTheTriangleIsCloser) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1, 1), w(0, 1);
  for (int trial = 0; trial < 200; ++trial) {
    const Eigen::Vector3d a(u(rng), u(rng), u(rng)), b(u(rng), u(rng), u(rng)), c(u(rng), u(rng), u(rng));
    const Eigen::Vector3d p(2 * u(rng), 2 * u(rng), 2 * u(rng));
    const Eigen::Vector3d x = ClosestPointOnTriangle(p, a, b, c);
    // x lies on the triangle: barycentric coordinates in [0, 1] (up to rounding).
    Eigen::Matrix<double, 3, 2> m;
    m << b - a, c - a;
    const Eigen::Vector2d bc = m.colPivHouseholderQr().solve(x - a);
    EXPECT_GE(bc.minCoeff(), -1e-9);
    EXPECT_LE(bc.sum(), 1 + 1e-9);
    const double best = (x - p).norm();
    for (int s = 0; s < 400; ++s) {
      double r1 = w(rng), r2 = w(rng);
      if (r1 + r2 > 1) r1 = 1 - r1, r2 = 1 - r2;
      const Eigen::Vector3d y = a + r1 * (b - a) + r2 * (c - a);
      EXPECT_GE((y - p).norm(), best - 1e-12);
    }
  }
}

TEST(TriangleMeshIndex, AgreesWithBruteForce) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1, 1);
  TriangleMesh mesh;
  for (int t = 0; t < 500; ++t) {
    const Eigen::Vector3d centre(u(rng), u(rng), u(rng));
    for (int k = 0; k < 3; ++k) mesh.vertices.push_back(centre + 0.1 * Eigen::Vector3d(u(rng), u(rng), u(rng)));
    mesh.triangles.emplace_back(3 * t, 3 * t + 1, 3 * t + 2);
    mesh.triangle_parts.push_back(t % 5);
  }
  const TriangleMeshIndex index(mesh);
  Points points;
  for (int i = 0; i < 2000; ++i) {
    const Eigen::Vector3d p(1.5 * u(rng), 1.5 * u(rng), 1.5 * u(rng));
    points.push_back(p);
    double best = 1e300;
    int best_t = -1;
    for (int t = 0; t < 500; ++t) {
      const auto& f = mesh.triangles[t];
      const double d2 = (ClosestPointOnTriangle(p, mesh.vertices[f[0]], mesh.vertices[f[1]], mesh.vertices[f[2]]) - p).squaredNorm();
      if (d2 < best) best = d2, best_t = t;
    }
    double d2 = 0;
    ASSERT_EQ(index.Nearest(p, &d2), best_t);
    EXPECT_EQ(d2, best);
  }
  const std::vector<int> parts = NearestTriangleParts(mesh, points);
  for (std::size_t i = 0; i < points.size(); ++i) EXPECT_EQ(parts[i], mesh.triangle_parts[index.Nearest(points[i])]);
}

TEST(NearestTriangleParts, PointsJustOffAShippedMeshGetTheirFacePart) {
  const TriangleMesh mesh = LoadTriangleMesh(PUGS_SOURCE_DIR "/samples/scenes/pugs_stool_0002/mesh.ply");
  Points points;
  std::vector<int> expected;
  for (std::size_t t = 0; t < mesh.triangles.size(); t += 7) {
    const auto& f = mesh.triangles[t];
    const Eigen::Vector3d a = mesh.vertices[f[0]], b = mesh.vertices[f[1]], c = mesh.vertices[f[2]];
    const Eigen::Vector3d n = (b - a).cross(c - a);
    if (n.norm() < 1e-12) continue;
    // Centroid pushed 0.1 mm outwards. Parts may touch (a leg's cap against the seat): keep
    // only points with no other part's face within 1 mm, whose part is then unambiguous.
    const Eigen::Vector3d p = (a + b + c) / 3 + 1e-4 * n.normalized();
    double other = 1e300;
    for (std::size_t u = 0; u < mesh.triangles.size(); ++u) {
      if (mesh.triangle_parts[u] == mesh.triangle_parts[t]) continue;
      const auto& g = mesh.triangles[u];
      other = std::min(other, (ClosestPointOnTriangle(p, mesh.vertices[g[0]], mesh.vertices[g[1]], mesh.vertices[g[2]]) - p).norm());
    }
    if (other < 1e-3) continue;
    points.push_back(p);
    expected.push_back(mesh.triangle_parts[t]);
  }
  EXPECT_EQ(NearestTriangleParts(mesh, points), expected);
  EXPECT_GT(points.size(), 200u);
  EXPECT_EQ(std::set<int>(expected.begin(), expected.end()), (std::set<int>{1, 2, 3}));
}

TEST(TriangleMeshIndex, RefusesAnEmptyMesh) {
  TriangleMesh empty;
  EXPECT_THROW(TriangleMeshIndex index(empty), DataError);
}

// fuzz_ply: an element without properties declaring 4e9 rows ahead of the vertices kept both PLY
// readers looping over rows of zero bytes. Now it is skipped at once and the missing vertex data
// is the error.
TEST(PlyReaders, SkipAnEmptyElementWithHugeRowCountAtOnce) {
  const auto regression = std::filesystem::path(PUGS_SOURCE_DIR) / "fuzz" / "regressions" / "ply_empty_element_rows.ply";
  try {
    LoadGaussianPly(regression);
    FAIL() << "expected a DataError";
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("ply_empty_element_rows.ply"), std::string::npos) << e.what();
  }
  try {
    LoadTriangleMesh(regression);
    FAIL() << "expected a DataError";
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("ply_empty_element_rows.ply"), std::string::npos) << e.what();
  }
}

// fuzz_ply: 4.4 million vertices declared in a short file made the reader allocate and construct
// them all before finding the file too short. The count is now checked against the bytes that
// follow the header.
TEST(PlyReaders, VertexCountBeyondTheFileIsRefusedBeforeAllocating) {
  const auto regression = std::filesystem::path(PUGS_SOURCE_DIR) / "fuzz" / "regressions" / "ply_vertex_count_beyond_file.ply";
  try {
    LoadGaussianPly(regression);
    FAIL() << "expected a DataError";
  } catch (const DataError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("ply_vertex_count_beyond_file.ply"), std::string::npos) << what;
    EXPECT_NE(what.find("file ends after 0 of 4427299 vertices"), std::string::npos) << what;
  }
}

}  // namespace
}  // namespace pugs::io
