// Explicit instantiations of the PCL algorithms pugs runs on GaussianPoint clouds. PCL's
// templates cost about a minute and 1.7 GB of compiler memory per TU, so they are compiled
// here once; everyone else includes the ordinary PCL headers (without PCL_NO_PRECOMPILE) and
// links these definitions.
#include "pugs/core/gaussian_point.h"

// clang-format off
#include <pcl/impl/pcl_base.hpp>
#include <pcl/search/impl/search.hpp>
#include <pcl/search/impl/kdtree.hpp>
#include <pcl/search/impl/organized.hpp>
#include <pcl/kdtree/impl/kdtree_flann.hpp>
#include <pcl/filters/impl/filter.hpp>
#include <pcl/filters/impl/filter_indices.hpp>
#include <pcl/filters/impl/voxel_grid.hpp>
#include <pcl/filters/impl/uniform_sampling.hpp>
#include <pcl/filters/impl/statistical_outlier_removal.hpp>
#include <pcl/filters/impl/extract_indices.hpp>
#include <pcl/filters/impl/crop_box.hpp>
// clang-format on

template class pcl::PCLBase<pugs::GaussianPoint>;
template class pcl::Filter<pugs::GaussianPoint>;
template class pcl::FilterIndices<pugs::GaussianPoint>;
template class pcl::VoxelGrid<pugs::GaussianPoint>;
template class pcl::UniformSampling<pugs::GaussianPoint>;
template class pcl::StatisticalOutlierRemoval<pugs::GaussianPoint>;
template class pcl::ExtractIndices<pugs::GaussianPoint>;
template class pcl::CropBox<pugs::GaussianPoint>;
template class pcl::KdTreeFLANN<pugs::GaussianPoint>;
template class pcl::search::Search<pugs::GaussianPoint>;
template class pcl::search::KdTree<pugs::GaussianPoint>;
template class pcl::search::OrganizedNeighbor<pugs::GaussianPoint>;
template void pcl::removeNaNFromPointCloud<pugs::GaussianPoint>(
    const pcl::PointCloud<pugs::GaussianPoint>&, pcl::Indices&);
