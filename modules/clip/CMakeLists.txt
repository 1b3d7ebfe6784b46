# pugs::clip — CLIP material probabilities of source points (issue 8 point 3): byte-level
# BPE tokenizer, ONNX image/text encoders through OpenCV DNN, part-label test mode.
# Needs the filters library (visibility.json) and vlm (materials.json); filters is added
# after the modules, so its target is resolved at generate time.
# (filters itself needs raster and vlm; keep this list in step with filters/CMakeLists.txt.)
foreach(needed io raster vlm)
  if(PUGS_MODULES AND NOT needed IN_LIST PUGS_MODULES)
    message(STATUS "pugs: skipping pugs_clip: needs the ${needed} module for pugs::filters (PUGS_MODULES)")
    return()
  endif()
endforeach()
if(NOT EXISTS ${PROJECT_SOURCE_DIR}/filters/CMakeLists.txt)
  message(STATUS "pugs: skipping pugs_clip: needs filters/")
  return()
endif()
pugs_add_module(NAME clip
  SRCS src/clip_stage.cpp src/encoders.cpp src/tokenizer.cpp src/material_probabilities.cpp
  PUBLIC_LINK pugs::core pugs::io pugs::vlm pugs::filters opencv_core opencv_dnn
  PRIVATE_LINK nlohmann_json::nlohmann_json opencv_imgproc opencv_imgcodecs ZLIB::ZLIB)

pugs_add_test(NAME clip_test
  SRCS tests/tokenizer_test.cpp tests/encoders_test.cpp tests/material_probabilities_test.cpp
       tests/clip_stage_test.cpp
  LINK pugs::clip nlohmann_json::nlohmann_json opencv_imgcodecs ZLIB::ZLIB)
# Runs bin/pugs_clip (skips if the app is not built).
pugs_add_test(NAME clip_app_test SRCS tests/app_test.cpp
  LINK pugs::clip nlohmann_json::nlohmann_json)
if(TARGET clip_app_test AND PUGS_BUILD_APPS)
  add_dependencies(clip_app_test pugs_clip_app)
endif()
