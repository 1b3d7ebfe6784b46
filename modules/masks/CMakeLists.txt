# pugs::masks — per-image binary mask sets (issue 6, point 1): the mask-set format, and the
# providers pugs_masks runs (import of SAM outputs, SAM through OpenCV DNN, classic OpenCV
# segmentation). See docs/masks.md.
pugs_add_module(NAME masks
  SRCS src/mask_set.cpp
  PUBLIC_LINK pugs::core opencv_core nlohmann_json::nlohmann_json
  PRIVATE_LINK opencv_imgcodecs opencv_imgproc)

pugs_add_test(NAME masks_test
  SRCS tests/mask_set_test.cpp
  LINK pugs::masks opencv_imgcodecs opencv_imgproc)
