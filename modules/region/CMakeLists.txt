# pugs::region — region-aware features (issue 6, points 2-3): contrastive feature training on
# frozen Gaussians through the rasterizer, kNN feature smoothing, parts by clustering the
# features. See docs/region.md.
if(NOT TARGET pugs::masks OR NOT TARGET pugs::raster_pcl)
  message(STATUS "pugs: skipping region: needs the masks and raster modules")
  return()
endif()

pugs_add_module(NAME region
  SRCS src/feature_smoothing.cpp src/region_features.cpp src/contrastive_loss.cpp src/segmentation.cpp
  PUBLIC_LINK pugs::masks pugs::raster_pcl pugs::raster pugs::io pugs::core opencv_core
  PRIVATE_LINK opencv_imgproc TBB::tbb)
# pugs_segment scales centres by filters' robust bounds: a header-only template, so only its
# include folder, not the filters library (which needs vlm, and is added after the modules).
target_include_directories(pugs_region PRIVATE ${PROJECT_SOURCE_DIR}/filters/include)

# Helper (not installed): label images (e.g. a sample's gt/part/) to a mask folder.
add_executable(region_labels_to_masks tools/labels_to_masks.cpp)
target_link_libraries(region_labels_to_masks PRIVATE pugs::masks opencv_imgcodecs)
set_target_properties(region_labels_to_masks PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)

# The tests score with the adjusted Rand index of pugs::eval (and pugs_segment needs it too).
if(NOT TARGET pugs::eval)
  message(STATUS "pugs: region tests skipped: pugs::eval is not built (PUGS_MODULES)")
  return()
endif()
pugs_add_test(NAME region_test
  SRCS tests/contrastive_loss_test.cpp tests/feature_smoothing_test.cpp tests/segmentation_test.cpp
       tests/region_features_test.cpp
  LINK pugs::region pugs::eval)

# App contract (runs bin/pugs_region_features and bin/pugs_segment; skips if they are not built):
# bad inputs refused with exit code and message and nothing written; a good run's files.
pugs_add_test(NAME region_app_test SRCS tests/region_app_test.cpp LINK pugs::region nlohmann_json::nlohmann_json)
if(TARGET region_app_test AND PUGS_BUILD_APPS)
  add_dependencies(region_app_test pugs_region_features pugs_segment)
endif()
