// Exact nearest-triangle queries (ground-truth part labels of points).
#include <algorithm>
#include <limits>

#include "pugs/core/error.h"
#include "pugs/io/mesh.h"

namespace pugs::io {

Eigen::Vector3d ClosestPointOnTriangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                       const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  // Voronoi regions of the vertices, edges and face (Ericson 5.1.5).
  const Eigen::Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return a;
  const Eigen::Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return b;
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) {
    const double denom = d1 - d3;
    return denom > 0 ? Eigen::Vector3d(a + (d1 / denom) * ab) : a;
  }
  const Eigen::Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return c;
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) {
    const double denom = d2 - d6;
    return denom > 0 ? Eigen::Vector3d(a + (d2 / denom) * ac) : a;
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    const double denom = (d4 - d3) + (d5 - d6);
    return denom > 0 ? Eigen::Vector3d(b + ((d4 - d3) / denom) * (c - b)) : b;
  }
  const double sum = va + vb + vc;
  if (!(sum > 0)) {
    // Degenerate (collinear) triangle: the nearest of its three edges.
    auto on_segment = [&](const Eigen::Vector3d& s, const Eigen::Vector3d& e) {
      const Eigen::Vector3d d = e - s;
      const double len2 = d.squaredNorm();
      const double t = len2 > 0 ? std::clamp((p - s).dot(d) / len2, 0.0, 1.0) : 0.0;
      return Eigen::Vector3d(s + t * d);
    };
    Eigen::Vector3d best = on_segment(a, b);
    for (const Eigen::Vector3d& q : {on_segment(b, c), on_segment(c, a)})
      if ((q - p).squaredNorm() < (best - p).squaredNorm()) best = q;
    return best;
  }
  const double v = vb / sum, w = vc / sum;
  return a + ab * v + ac * w;
}

namespace {
constexpr int kLeafSize = 4;

double BoxSquaredDistance(const Eigen::Vector3d& p, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
  const Eigen::Vector3d d = (lo - p).cwiseMax(p - hi).cwiseMax(0.0);
  return d.squaredNorm();
}
}  // namespace

TriangleMeshIndex::TriangleMeshIndex(const TriangleMesh& mesh) : mesh_(mesh) {
  if (mesh.triangles.empty()) throw DataError("mesh has no triangles to index");
  const int n = static_cast<int>(mesh.triangles.size());
  order_.resize(n);
  std::vector<Eigen::Vector3d, Eigen::aligned_allocator<Eigen::Vector3d>> centroids(n);
  for (int t = 0; t < n; ++t) {
    order_[t] = t;
    const auto& f = mesh.triangles[t];
    centroids[t] = (mesh.vertices[f[0]] + mesh.vertices[f[1]] + mesh.vertices[f[2]]) / 3.0;
  }
  nodes_.reserve(2 * (n / kLeafSize + 1));
  Build(0, n, centroids);
}

int TriangleMeshIndex::Build(int first, int count,
                             std::vector<Eigen::Vector3d, Eigen::aligned_allocator<Eigen::Vector3d>>& centroids) {
  const int id = static_cast<int>(nodes_.size());
  nodes_.emplace_back();
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d hi = -lo, clo = lo, chi = hi;
  for (int i = first; i < first + count; ++i) {
    const auto& f = mesh_.triangles[order_[i]];
    for (int k = 0; k < 3; ++k) {
      lo = lo.cwiseMin(mesh_.vertices[f[k]]);
      hi = hi.cwiseMax(mesh_.vertices[f[k]]);
    }
    clo = clo.cwiseMin(centroids[order_[i]]);
    chi = chi.cwiseMax(centroids[order_[i]]);
  }
  nodes_[id].lo = lo;
  nodes_[id].hi = hi;
  if (count <= kLeafSize) {
    nodes_[id].first = first;
    nodes_[id].count = count;
    return id;
  }
  int axis = 0;
  (chi - clo).maxCoeff(&axis);
  const int mid = first + count / 2;
  std::nth_element(order_.begin() + first, order_.begin() + mid, order_.begin() + first + count,
                   [&](int a, int b) { return centroids[a][axis] < centroids[b][axis] || (centroids[a][axis] == centroids[b][axis] && a < b); });
  const int left = Build(first, mid - first, centroids);
  const int right = Build(mid, first + count - mid, centroids);
  nodes_[id].left = left;
  nodes_[id].right = right;
  return id;
}

int TriangleMeshIndex::Nearest(const Eigen::Vector3d& p, double* squared_distance) const {
  double best = std::numeric_limits<double>::infinity();
  int best_t = -1;
  int stack[128];
  int top = 0;
  stack[top++] = 0;
  while (top > 0) {
    const Node& node = nodes_[stack[--top]];
    if (BoxSquaredDistance(p, node.lo, node.hi) > best) continue;
    if (node.left < 0) {
      for (int i = node.first; i < node.first + node.count; ++i) {
        const int t = order_[i];
        const auto& f = mesh_.triangles[t];
        const double d2 = (ClosestPointOnTriangle(p, mesh_.vertices[f[0]], mesh_.vertices[f[1]], mesh_.vertices[f[2]]) - p).squaredNorm();
        if (d2 < best || (d2 == best && t < best_t)) {
          best = d2;
          best_t = t;
        }
      }
      continue;
    }
    // Visit the nearer child first (pushed last).
    const Node& l = nodes_[node.left];
    const Node& r = nodes_[node.right];
    const double dl = BoxSquaredDistance(p, l.lo, l.hi), dr = BoxSquaredDistance(p, r.lo, r.hi);
    if (dl <= dr) {
      stack[top++] = node.right;
      stack[top++] = node.left;
    } else {
      stack[top++] = node.left;
      stack[top++] = node.right;
    }
  }
  if (squared_distance) *squared_distance = best;
  return best_t;
}

std::vector<int> NearestTriangleParts(const TriangleMesh& mesh,
                                      const std::vector<Eigen::Vector3d, Eigen::aligned_allocator<Eigen::Vector3d>>& points) {
  const TriangleMeshIndex index(mesh);
  std::vector<int> parts(points.size());
  for (std::size_t i = 0; i < points.size(); ++i) parts[i] = mesh.triangle_parts[index.Nearest(points[i])];
  return parts;
}

}  // namespace pugs::io
