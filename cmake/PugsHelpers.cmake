# One helper per kind of target, like PCL_SUBSYS_* / COLMAP_ADD_LIBRARY.
include(CMakeParseArguments)

# While several people work in one tree, a module whose sources are not all written yet
# would break everyone's configure. With PUGS_ALLOW_INCOMPLETE such targets are skipped with
# a warning; scripts/test.sh and CI configure with it OFF, so a missing file fails there.
option(PUGS_ALLOW_INCOMPLETE "Skip targets whose source files are missing" ON)
function(pugs_sources_exist out_var target)
  set(ok TRUE)
  foreach(src IN LISTS ARGN)
    if(NOT IS_ABSOLUTE "${src}")
      set(src "${CMAKE_CURRENT_SOURCE_DIR}/${src}")
    endif()
    if(NOT EXISTS "${src}")
      set(ok FALSE)
      if(PUGS_ALLOW_INCOMPLETE)
        message(WARNING "pugs: skipping ${target}: missing ${src}")
      else()
        message(FATAL_ERROR "pugs: ${target}: missing source ${src}")
      endif()
      break()
    endif()
  endforeach()
  set(${out_var} ${ok} PARENT_SCOPE)
endfunction()

# pugs_add_module(NAME core SRCS src/a.cpp ... [PUBLIC_LINK ...] [PRIVATE_LINK ...])
# Creates static library pugs_<name> with alias pugs::<name>; public headers in include/.
function(pugs_add_module)
  cmake_parse_arguments(M "" "NAME" "SRCS;PUBLIC_LINK;PRIVATE_LINK" ${ARGN})
  pugs_sources_exist(ok pugs_${M_NAME} ${M_SRCS})
  if(NOT ok)
    return()
  endif()
  add_library(pugs_${M_NAME} STATIC ${M_SRCS})
  add_library(pugs::${M_NAME} ALIAS pugs_${M_NAME})
  target_include_directories(pugs_${M_NAME} PUBLIC
    $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
  target_link_libraries(pugs_${M_NAME} PUBLIC ${M_PUBLIC_LINK} PRIVATE ${M_PRIVATE_LINK})
endfunction()

# pugs_add_simd_sources(TARGET t LEVEL avx2|avx512|avx512bf16 SRCS ...)
# Adds kernel sources compiled for a wider ISA. Such files must not include Eigen or PCL
# headers (Eigen's alignment would change and break the ABI with Debian's PCL); callers
# select them at run time by CPU features.
function(pugs_add_simd_sources)
  cmake_parse_arguments(S "" "TARGET;LEVEL" "SRCS" ${ARGN})
  if(NOT TARGET ${S_TARGET})
    return()
  endif()
  if(S_LEVEL STREQUAL "avx2")
    set(flags -mavx2 -mfma -mf16c)
  elseif(S_LEVEL STREQUAL "avx512")
    set(flags -mavx2 -mfma -mf16c -mavx512f -mavx512dq -mavx512bw -mavx512vl)
  elseif(S_LEVEL STREQUAL "avx512bf16")
    set(flags -mavx2 -mfma -mf16c -mavx512f -mavx512dq -mavx512bw -mavx512vl -mavx512bf16)
  else()
    message(FATAL_ERROR "pugs_add_simd_sources: unknown LEVEL ${S_LEVEL}")
  endif()
  target_sources(${S_TARGET} PRIVATE ${S_SRCS})
  set_source_files_properties(${S_SRCS} PROPERTIES COMPILE_OPTIONS "${flags}")
endfunction()

# pugs_add_test(NAME io_ply_test SRCS ... [LINK ...] [LABELS slow ...] [TIMEOUT s])
# A GoogleTest executable; each TEST becomes a ctest test. PUGS_SOURCE_DIR points at the
# source tree so tests can find shipped fixtures in tests/data and samples/.
function(pugs_add_test)
  if(NOT PUGS_BUILD_TESTS)
    return()
  endif()
  cmake_parse_arguments(T "" "NAME;TIMEOUT" "SRCS;LINK;LABELS" ${ARGN})
  pugs_sources_exist(ok ${T_NAME} ${T_SRCS})
  if(NOT ok)
    return()
  endif()
  if(NOT T_TIMEOUT)
    set(T_TIMEOUT 300)
  endif()
  add_executable(${T_NAME} ${T_SRCS})
  target_link_libraries(${T_NAME} PRIVATE ${T_LINK} GTest::gtest_main GTest::gmock)
  target_compile_definitions(${T_NAME} PRIVATE
    PUGS_SOURCE_DIR="${PROJECT_SOURCE_DIR}" PUGS_BINARY_DIR="${PROJECT_BINARY_DIR}")
  set(labels ${T_LABELS})
  if(NOT labels)
    set(labels unit)
  endif()
  # Model tests compare with float references at float's tolerances: a user's
  # PUGS_ONNX_PRECISION=bf16 must not leak in (the bf16 layers have tests of their own).
  gtest_discover_tests(${T_NAME} DISCOVERY_TIMEOUT 120 TEST_PREFIX "${T_NAME}."
    PROPERTIES LABELS "${labels}" TIMEOUT ${T_TIMEOUT} ENVIRONMENT "PUGS_ONNX_PRECISION=fp32"
    WORKING_DIRECTORY ${PROJECT_BINARY_DIR})
endfunction()

# pugs_add_app(NAME pugs_info SRCS ... [LINK ...]): a pugs_<verb> program in <build>/bin.
function(pugs_add_app)
  cmake_parse_arguments(A "" "NAME" "SRCS;LINK" ${ARGN})
  pugs_sources_exist(ok ${A_NAME} ${A_SRCS})
  foreach(lib IN LISTS A_LINK)
    if(lib MATCHES "^pugs::" AND NOT TARGET ${lib})
      message(STATUS "pugs: skipping ${A_NAME}: ${lib} is not built (PUGS_MODULES)")
      set(ok FALSE)
    endif()
  endforeach()
  if(NOT ok)
    return()
  endif()
  # A module may share the verb's name (module reconstruct, app pugs_reconstruct): then the
  # executable target is <name>_app, and the program is still bin/<name>.
  set(target ${A_NAME})
  if(TARGET ${target})
    set(target ${A_NAME}_app)
  endif()
  add_executable(${target} ${A_SRCS})
  target_link_libraries(${target} PRIVATE ${A_LINK})
  set_target_properties(${target} PROPERTIES OUTPUT_NAME ${A_NAME}
    RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
  set_property(GLOBAL APPEND PROPERTY PUGS_APP_TARGETS ${target})
endfunction()

# pugs_add_benchmark(NAME bench_raster SRCS ... [LINK ...]): Google Benchmark program in <build>/bench.
function(pugs_add_benchmark)
  if(NOT PUGS_BUILD_BENCHMARKS)
    return()
  endif()
  cmake_parse_arguments(B "" "NAME" "SRCS;LINK" ${ARGN})
  pugs_sources_exist(ok ${B_NAME} ${B_SRCS})
  if(NOT ok)
    return()
  endif()
  add_executable(${B_NAME} ${B_SRCS})
  target_link_libraries(${B_NAME} PRIVATE ${B_LINK} benchmark::benchmark)
  set_target_properties(${B_NAME} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)
endfunction()
