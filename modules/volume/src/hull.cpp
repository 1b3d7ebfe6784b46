// The only TU that instantiates CGAL (about 35 s to compile, deps.md section 6).
#include "pugs/volume/hull.h"

#include <CGAL/Alpha_shape_3.h>
#include <CGAL/Alpha_shape_cell_base_3.h>
#include <CGAL/Alpha_shape_vertex_base_3.h>
#include <CGAL/Delaunay_triangulation_3.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/measure.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/convex_hull_3.h>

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
  out.volume_m3 = std::abs(CGAL::Polygon_mesh_processing::volume(hull));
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
