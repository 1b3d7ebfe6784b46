find_package(Git QUIET)
set(PUGS_GIT_HASH "unknown")
if(GIT_FOUND)
  execute_process(COMMAND ${GIT_EXECUTABLE} rev-parse --short HEAD
    WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} OUTPUT_VARIABLE PUGS_GIT_HASH
    OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
  if(NOT PUGS_GIT_HASH)
    set(PUGS_GIT_HASH "unknown")
  endif()
endif()

# Order by compile time (PCL's habit): the PCL template instantiations first.
pugs_add_module(NAME core
  SRCS src/pcl_instantiations.cpp src/gaussian_point.cpp src/conventions.cpp src/app.cpp
       src/atomic_file.cpp src/log.cpp
  PUBLIC_LINK pugs_pcl Eigen3::Eigen CLI11::CLI11
  PRIVATE_LINK TBB::tbb OpenMP::OpenMP_CXX)
set_source_files_properties(src/app.cpp PROPERTIES COMPILE_DEFINITIONS
  "PUGS_VERSION=\"${PROJECT_VERSION}\";PUGS_GIT_HASH=\"${PUGS_GIT_HASH}\"")

pugs_add_test(NAME core_test
  SRCS tests/gaussian_point_test.cpp tests/pcl_algorithms_test.cpp tests/conventions_test.cpp
       tests/app_test.cpp
  LINK pugs::core)

# pugs/core/parallel.h is header-only (oneTBB and std::thread): its test does not link the
# core library (PCL), so the TSan build (scripts/sanitize.sh tsan) can run it cheaply.
pugs_add_test(NAME core_parallel_test SRCS tests/parallel_test.cpp LINK TBB::tbb Threads::Threads)
if(TARGET core_parallel_test)
  target_include_directories(core_parallel_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/include)
endif()

# Stale temporaries of killed writers and whole-folder outputs (atomic_file.h, issue 12).
pugs_add_test(NAME core_atomic_file_test SRCS tests/atomic_file_test.cpp LINK pugs::core TIMEOUT 60)
