# pugs::filters — PCL-style filters on Gaussian clouds (issue 8): source sampling, per-view
# visibility, material propagation, material-map pictures. Public headers in
# include/pugs/filters/, template definitions in impl/*.hpp, the explicit instantiations for
# GaussianPoint in src/filters.cpp (listed first: the slowest TU).
if(NOT TARGET pugs::raster_pcl OR NOT TARGET pugs::vlm)
  message(STATUS "pugs: skipping pugs_filters: needs pugs::raster_pcl and pugs::vlm (PUGS_MODULES)")
  return()
endif()
pugs_add_module(NAME filters
  SRCS src/filters.cpp src/material_propagation.cpp src/rendered_depth.cpp src/material_map.cpp
       src/material_fields.cpp src/source_visibility.cpp
  PUBLIC_LINK pugs::core pugs::io pugs::raster_pcl pugs::vlm opencv_core
  PRIVATE_LINK nlohmann_json::nlohmann_json opencv_imgproc TBB::tbb)

pugs_add_test(NAME filters_test
  SRCS tests/source_visibility_test.cpp tests/source_sampler_test.cpp tests/visibility_filter_test.cpp
       tests/material_propagation_test.cpp
  LINK pugs::filters)

# Runs bin/pugs_sources and bin/pugs_propagate (skips if they are not built).
pugs_add_test(NAME filters_app_test SRCS tests/app_test.cpp
  LINK pugs::filters nlohmann_json::nlohmann_json opencv_core)
if(TARGET filters_app_test AND PUGS_BUILD_APPS)
  foreach(app pugs_sources pugs_propagate)
    if(TARGET ${app})
      add_dependencies(filters_app_test ${app})
    endif()
  endforeach()
endif()

# Measurements on the shipped samples (docs/filters.md); not part of the default build.
pugs_sources_exist(measure_ok filters_measure tools/filters_measure.cpp)
if(measure_ok)
  add_executable(filters_measure EXCLUDE_FROM_ALL tools/filters_measure.cpp)
  target_link_libraries(filters_measure PRIVATE pugs::filters nlohmann_json::nlohmann_json opencv_imgcodecs)
endif()
