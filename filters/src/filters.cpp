// Explicit instantiations of the filter templates for pugs::GaussianPoint (PCL's
// PCL_INSTANTIATE habit): users include the ordinary headers and link pugs::filters.
#include "pugs/core/gaussian_point.h"
#include "pugs/filters/impl/source_sampler.hpp"
#include "pugs/filters/impl/visibility_filter.hpp"

namespace pugs::filters {

template class SourceSampler<GaussianPoint>;
template class VisibilityFilter<GaussianPoint>;
template class SourceSampler<pcl::PointXYZ>;
template class VisibilityFilter<pcl::PointXYZ>;

namespace internal {
bool MaskAllows(const cv::Mat& mask, int x, int y, double threshold) {
  const double value = mask.type() == CV_8UC1 ? mask.at<std::uint8_t>(y, x) / 255.0 : mask.at<float>(y, x);
  return value >= threshold;
}
}  // namespace internal

const char* OcclusionTestName(OcclusionTest test) {
  switch (test) {
    case OcclusionTest::kRenderedDepth: return "rendered-depth";
    case OcclusionTest::kZBuffer: return "zbuffer";
    case OcclusionTest::kNone: return "none";
  }
  return "?";
}

bool ParseOcclusionTest(const std::string& name, OcclusionTest* test) {
  for (const OcclusionTest t : {OcclusionTest::kRenderedDepth, OcclusionTest::kZBuffer, OcclusionTest::kNone}) {
    if (name == OcclusionTestName(t)) {
      *test = t;
      return true;
    }
  }
  return false;
}

}  // namespace pugs::filters
