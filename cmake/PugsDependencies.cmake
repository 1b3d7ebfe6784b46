# All third-party packages, found once. See docs/architecture.md for which module uses what.
find_package(PCL 1.13 REQUIRED COMPONENTS common io kdtree search filters sample_consensus segmentation)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs calib3d dnn ximgproc aruco videoio)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(CURL REQUIRED)
find_package(OpenMP REQUIRED)
find_package(TBB REQUIRED)
find_package(Threads REQUIRED)
find_package(ZLIB REQUIRED)  # gzip-compressed CLIP BPE vocabularies
# OpenVDB ships only a Find module, in a non-standard folder.
list(APPEND CMAKE_MODULE_PATH /usr/lib/x86_64-linux-gnu/cmake/OpenVDB)
find_package(OpenVDB QUIET)
find_package(CGAL QUIET)
if(PUGS_BUILD_TESTS)
  find_package(GTest REQUIRED)
  include(GoogleTest)
endif()
if(PUGS_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
endif()

# PCL as one interface target, so modules say `pugs_pcl` instead of repeating variables.
add_library(pugs_pcl INTERFACE)
target_include_directories(pugs_pcl SYSTEM INTERFACE ${PCL_INCLUDE_DIRS})
target_compile_definitions(pugs_pcl INTERFACE ${PCL_DEFINITIONS})
target_link_libraries(pugs_pcl INTERFACE ${PCL_LIBRARIES})
