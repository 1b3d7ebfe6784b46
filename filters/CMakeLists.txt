# pugs::filters — PCL-style filters on Gaussian clouds (issue 8): source sampling, per-view
# visibility, material propagation. Public headers in include/pugs/filters/, template
# definitions in impl/*.hpp, the explicit instantiations for GaussianPoint in src/.
if(NOT TARGET pugs::io)
  message(STATUS "pugs: skipping pugs_filters: needs pugs::io (PUGS_MODULES)")
  return()
endif()
pugs_add_module(NAME filters
  SRCS src/source_visibility.cpp
  PUBLIC_LINK pugs::core pugs::io
  PRIVATE_LINK nlohmann_json::nlohmann_json)

pugs_add_test(NAME filters_test
  SRCS tests/source_visibility_test.cpp
  LINK pugs::filters)
