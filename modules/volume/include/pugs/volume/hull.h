/// \file hull.h
/// \brief CGAL reference volumes of the Gaussian centres: the convex hull (an upper bound for
/// the enclosed volume) and an alpha shape. CGAL stays inside hull.cpp.
#pragma once

#include <cstddef>

#include "pugs/core/gaussian_point.h"

namespace pugs::volume {

struct HullVolume {
  double volume_m3 = 0.0;
  std::size_t points = 0;
  std::size_t faces = 0;  ///< Hull facets, or alpha-shape interior cells.
};

/// \brief Volume of the convex hull of the Gaussian centres (CGAL convex_hull_3 +
/// PMP::volume). Throws DataError for fewer than 4 points or a flat point set.
HullVolume ConvexHullVolume(const GaussianCloud& cloud);

/// \brief Volume of the regularised alpha shape of the centres with the given alpha radius
/// (metres; CGAL's alpha is its square): the sum of the interior Delaunay cells.
HullVolume AlphaShapeVolume(const GaussianCloud& cloud, double alpha_radius);

}  // namespace pugs::volume
