// The only TU that instantiates CGAL (about 35 s to compile, deps.md section 6).
#include "pugs/volume/hull.h"

#include <CGAL/Alpha_shape_3.h>
#include <CGAL/Alpha_shape_cell_base_3.h>
#include <CGAL/Alpha_shape_vertex_base_3.h>
#include <CGAL/Delaunay_triangulation_3.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/convex_hull_3.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

#include "pugs/core/error.h"

namespace pugs::volume {

namespace {
using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = Kernel::Point_3;

std::vector<Point> Centres(const GaussianCloud& cloud) {
  std::vector<Point> points;
  points.reserve(cloud.size());
  for (const auto& p : cloud)
    if (std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z)) points.emplace_back(p.x, p.y, p.z);
  if (points.size() < 4) throw DataError("hull: fewer than 4 Gaussian centres");
  return points;
}
}  // namespace

HullVolume ConvexHullVolume(const GaussianCloud& cloud) {
  const std::vector<Point> points = Centres(cloud);
  CGAL::Surface_mesh<Point> hull;
  CGAL::convex_hull_3(points.begin(), points.end(), hull);
  if (hull.number_of_faces() < 4 || !CGAL::is_closed(hull))
    throw DataError("hull: the Gaussian centres are flat; their convex hull has no volume");
  HullVolume out;
  out.points = points.size();
  out.faces = hull.number_of_faces();
  // The sum of the faces' tetrahedra in a fixed order (PMP::volume sums in face-container
  // order, which differed between runs in its last bits): each face as its vertices rotated so
  // that the smallest comes first, faces sorted, all tetrahedra against the smallest vertex.
  using Triangle = std::array<Point, 3>;
  std::vector<Triangle> faces;
  faces.reserve(hull.number_of_faces());
  for (const auto f : hull.faces()) {
    Triangle t;
    int i = 0;
    for (const auto v : CGAL::vertices_around_face(hull.halfedge(f), hull))
      t[std::size_t(i++)] = hull.point(v);
    std::rotate(t.begin(), std::min_element(t.begin(), t.end()), t.end());  // keeps the orientation
    faces.push_back(t);
  }
  std::sort(faces.begin(), faces.end());
  const Point& apex = faces.front()[0];
  double signed_volume = 0.0;
  for (const Triangle& t : faces) signed_volume += CGAL::to_double(CGAL::volume(apex, t[0], t[1], t[2]));
  out.volume_m3 = std::abs(signed_volume);
  return out;
}

HullVolume AlphaShapeVolume(const GaussianCloud& cloud, double alpha_radius) {
  if (!(alpha_radius > 0.0)) throw OptionError("alpha radius must be > 0");
  using Vb = CGAL::Alpha_shape_vertex_base_3<Kernel>;
  using Fb = CGAL::Alpha_shape_cell_base_3<Kernel>;
  using Tds = CGAL::Triangulation_data_structure_3<Vb, Fb>;
  using Delaunay = CGAL::Delaunay_triangulation_3<Kernel, Tds, CGAL::Fast_location>;
  using AlphaShape = CGAL::Alpha_shape_3<Delaunay>;
  const std::vector<Point> points = Centres(cloud);
  AlphaShape shape(points.begin(), points.end(), alpha_radius * alpha_radius, AlphaShape::REGULARIZED);
  HullVolume out;
  out.points = points.size();
  for (auto cell = shape.finite_cells_begin(); cell != shape.finite_cells_end(); ++cell) {
    if (shape.classify(cell) != AlphaShape::INTERIOR) continue;
    out.volume_m3 += std::abs(CGAL::to_double(Kernel().compute_volume_3_object()(
        cell->vertex(0)->point(), cell->vertex(1)->point(), cell->vertex(2)->point(), cell->vertex(3)->point())));
    ++out.faces;
  }
  return out;
}

}  // namespace pugs::volume
