# libFuzzer targets for every pugs parser (issue 12). Configured only with
# -DPUGS_BUILD_FUZZERS=ON and clang. Built and run by scripts/fuzz.sh; see docs/reliability.md.
#
# The fuzzers link their own small libraries, compiled from exactly the module sources the
# parsers need (all instrumented: coverage feedback for libFuzzer, ASan, UBSan without
# recovery). The modules' full libraries would add the PCL filter instantiations, the CLI,
# the HTTP client and the mesh code: a long build under sanitizers for code no fuzz input
# reaches. A parser that starts calling into another source file shows up as a link error here.
foreach(lib pugs::core pugs::io)
  if(NOT TARGET ${lib})
    message(FATAL_ERROR "fuzz: needs ${lib} (PUGS_MODULES must include core;io)")
  endif()
endforeach()

set(pugs_fuzz_flags -fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined)
set(src ${PROJECT_SOURCE_DIR})

# pugs_add_fuzz_library(NAME n SRCS ... INCLUDES ... LINK ...)
function(pugs_add_fuzz_library)
  cmake_parse_arguments(L "" "NAME" "SRCS;INCLUDES;LINK" ${ARGN})
  add_library(${L_NAME} STATIC ${L_SRCS})
  target_include_directories(${L_NAME} PUBLIC ${L_INCLUDES})
  target_link_libraries(${L_NAME} PUBLIC ${L_LINK})
  target_compile_options(${L_NAME} PRIVATE ${pugs_fuzz_flags})
endfunction()

pugs_add_fuzz_library(NAME pugs_fuzz_core
  SRCS ${src}/modules/core/src/gaussian_point.cpp ${src}/modules/core/src/conventions.cpp
       ${src}/modules/core/src/atomic_file.cpp ${src}/modules/core/src/log.cpp
  INCLUDES ${src}/modules/core/include
  LINK pugs_pcl Eigen3::Eigen)
pugs_add_fuzz_library(NAME pugs_fuzz_io
  SRCS ${src}/modules/io/src/pcd_io.cpp ${src}/modules/io/src/scene.cpp ${src}/modules/io/src/colmap.cpp
       ${src}/modules/io/src/ply_io.cpp ${src}/modules/io/src/gaussian_io.cpp ${src}/modules/io/src/camera.cpp
  INCLUDES ${src}/modules/io/include
  LINK pugs_fuzz_core opencv_core opencv_imgcodecs opencv_imgproc opencv_calib3d nlohmann_json::nlohmann_json)
pugs_add_fuzz_library(NAME pugs_fuzz_vlm
  SRCS ${src}/modules/vlm/src/answer_parser.cpp ${src}/modules/vlm/src/materials.cpp
  INCLUDES ${src}/modules/vlm/include
  LINK pugs_fuzz_core nlohmann_json::nlohmann_json)
pugs_add_fuzz_library(NAME pugs_fuzz_masks
  SRCS ${src}/modules/masks/src/mask_set.cpp
  INCLUDES ${src}/modules/masks/include
  LINK pugs_fuzz_core opencv_core opencv_imgcodecs opencv_imgproc nlohmann_json::nlohmann_json)
# The visibility.json reader of filters/ (the filters library itself needs the rasterizer).
pugs_add_fuzz_library(NAME pugs_fuzz_visibility
  SRCS ${src}/filters/src/source_visibility.cpp
  INCLUDES ${src}/filters/include
  LINK pugs_fuzz_core nlohmann_json::nlohmann_json)

# pugs_add_fuzzer(NAME pcd LINK ...): fuzz/fuzz_<name>.cpp -> <build>/fuzz/fuzz_<name>.
function(pugs_add_fuzzer)
  cmake_parse_arguments(F "" "NAME" "LINK" ${ARGN})
  add_executable(fuzz_${F_NAME} fuzz_${F_NAME}.cpp)
  target_link_libraries(fuzz_${F_NAME} PRIVATE ${F_LINK})
  target_compile_options(fuzz_${F_NAME} PRIVATE ${pugs_fuzz_flags})
  target_link_options(fuzz_${F_NAME} PRIVATE -fsanitize=fuzzer)
  set_target_properties(fuzz_${F_NAME} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/fuzz)
endfunction()

pugs_add_fuzzer(NAME pcd LINK pugs_fuzz_io)
pugs_add_fuzzer(NAME ply LINK pugs_fuzz_io)
pugs_add_fuzzer(NAME colmap_bin LINK pugs_fuzz_io)
pugs_add_fuzzer(NAME colmap_txt LINK pugs_fuzz_io)
pugs_add_fuzzer(NAME transforms LINK pugs_fuzz_io)
pugs_add_fuzzer(NAME answer LINK pugs_fuzz_vlm)
pugs_add_fuzzer(NAME materials_json LINK pugs_fuzz_vlm)
pugs_add_fuzzer(NAME mask_index LINK pugs_fuzz_masks)
pugs_add_fuzzer(NAME visibility LINK pugs_fuzz_visibility)

# Seed generator (an ordinary program): small valid files written by pugs' own writers.
add_executable(fuzz_make_seeds make_seeds.cpp)
target_link_libraries(fuzz_make_seeds PRIVATE pugs_fuzz_io pugs_fuzz_vlm pugs_fuzz_masks pugs_fuzz_visibility
  nlohmann_json::nlohmann_json opencv_core)
set_target_properties(fuzz_make_seeds PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/fuzz)
