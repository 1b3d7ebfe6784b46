cmake_minimum_required(VERSION 3.16)
# C is required: VTK 9.1 (pulled in by PCL) does find_package(MPI COMPONENTS C).
project(pugs VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(PUGS_BUILD_TESTS "Build the GoogleTest suite" ON)
option(PUGS_BUILD_BENCHMARKS "Build the Google Benchmark programs" ON)
option(PUGS_BUILD_APPS "Build the pugs_<verb> programs" ON)
set(PUGS_MODULES "" CACHE STRING "Only these modules (;-list), for partial builds; empty = all")
set(PUGS_SANITIZE "" CACHE STRING "Sanitizers to build with, e.g. address,undefined or thread")
option(PUGS_BUILD_FUZZERS "Build the libFuzzer targets in fuzz/ (clang; scripts/fuzz.sh)" OFF)

# ABI: Debian's PCL is built for baseline x86-64 with 16-byte Eigen alignment. Every TU that
# may touch Eigen-bearing PCL objects must keep that alignment, so the project-wide level is
# x86-64-v2 (no AVX, Eigen alignment stays 16). Wide-SIMD kernels live in TUs that include no
# Eigen/PCL header and get their own flags (see pugs_add_simd_sources), dispatched at run time.
if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
  add_compile_options(-march=x86-64-v2)
endif()
add_compile_options(-Wall -Wextra)
if(PUGS_SANITIZE)
  # Reports need line tables only: -g1 unless the build type already carries full debug info
  # (scripts/sanitize.sh builds RelWithDebInfo as -O1 -g1 to cut the compile time).
  add_compile_options(-fsanitize=${PUGS_SANITIZE} -fno-omit-frame-pointer)
  if(NOT CMAKE_BUILD_TYPE MATCHES "^(Debug|RelWithDebInfo)$")
    add_compile_options(-g1)
  endif()
  add_link_options(-fsanitize=${PUGS_SANITIZE})
  # TSan cannot see the synchronisation inside Debian's uninstrumented libtbb: pugs'
  # parallel loops (pugs/core/parallel.h) run on std::thread instead.
  if(PUGS_SANITIZE MATCHES "thread")
    add_compile_definitions(PUGS_PARALLEL_STD_THREADS=1)
  endif()
endif()
if(PUGS_BUILD_FUZZERS)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "PUGS_BUILD_FUZZERS needs clang (libFuzzer): configure with CXX=clang++ (scripts/fuzz.sh does)")
  endif()
  # fuzz/CMakeLists.txt instruments the parser sources (coverage, ASan, UBSan); every program
  # links the sanitizer runtimes, only the fuzz targets link libFuzzer's main.
  add_compile_options(-fno-omit-frame-pointer -gline-tables-only)
  add_link_options(-fsanitize=address,undefined)
endif()

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(PugsDependencies)
include(PugsHelpers)

if(PUGS_BUILD_TESTS)
  enable_testing()
endif()

# Modules: every folder of modules/ with a CMakeLists.txt is one library pugs::<name>.
file(GLOB pugs_module_lists CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/modules/*/CMakeLists.txt)
list(SORT pugs_module_lists)
foreach(list_file IN LISTS pugs_module_lists)
  get_filename_component(dir ${list_file} DIRECTORY)
  get_filename_component(module ${dir} NAME)
  if(PUGS_MODULES AND NOT module IN_LIST PUGS_MODULES)
    continue()
  endif()
  add_subdirectory(${dir})
endforeach()
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/filters/CMakeLists.txt)
  add_subdirectory(filters)
endif()
if(PUGS_BUILD_APPS)
  add_subdirectory(apps)
endif()
if(PUGS_BUILD_TESTS)
  add_subdirectory(tests)
endif()
if(PUGS_BUILD_FUZZERS)
  add_subdirectory(fuzz)
endif()
