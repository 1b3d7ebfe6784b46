# pugs::masks — per-image binary mask sets (issue 6, point 1): the mask-set format, and the
# providers pugs_masks runs (import of SAM outputs, SAM through OpenCV DNN, classic OpenCV
# segmentation). See docs/masks.md.
pugs_add_module(NAME masks
  SRCS src/classic.cpp src/sam_onnx.cpp src/sam_import.cpp src/mask_set.cpp
  # pugs::io is public for the app (scenes, images), which links pugs::masks alone.
  PUBLIC_LINK pugs::core pugs::io opencv_core nlohmann_json::nlohmann_json
  PRIVATE_LINK opencv_imgcodecs opencv_imgproc opencv_ximgproc opencv_dnn)

pugs_add_test(NAME masks_test
  SRCS tests/mask_set_test.cpp tests/classic_test.cpp tests/sam_import_test.cpp tests/sam_onnx_test.cpp
  LINK pugs::masks opencv_imgcodecs opencv_imgproc opencv_dnn)
# Runs bin/pugs_masks (skips if the app is not built).
pugs_add_test(NAME masks_app_test SRCS tests/app_test.cpp LINK pugs::masks opencv_imgcodecs opencv_imgproc)
if(TARGET masks_app_test AND PUGS_BUILD_APPS)
  add_dependencies(masks_app_test pugs_masks_app)
endif()
# Classic masks against the samples' ground-truth part images (prints the agreement numbers).
pugs_add_test(NAME masks_samples_test SRCS tests/samples_test.cpp LINK pugs::masks opencv_imgcodecs)
# Mask-set reading benchmark (scripts/bench.sh --masks).
pugs_add_benchmark(NAME bench_masks SRCS bench/bench_masks.cpp LINK pugs::masks opencv_imgcodecs opencv_imgproc)
