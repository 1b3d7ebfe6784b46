# CPU 3D Gaussian Splatting training with the PUGS/PGSR geometry regularisers.
# The library cannot be called pugs_reconstruct (that is the app's name), so it is
# pugs_reconstruction with the alias pugs::reconstruct, as modules/vlm does.
pugs_add_module(NAME reconstruction
  SRCS src/trainer.cpp src/setup.cpp src/evaluation.cpp src/losses.cpp
  PUBLIC_LINK pugs::raster pugs::raster_pcl pugs::io pugs::core
    nlohmann_json::nlohmann_json opencv_core opencv_imgproc opencv_imgcodecs)
if(TARGET pugs_reconstruction)
  add_library(pugs::reconstruct ALIAS pugs_reconstruction)
endif()

pugs_add_test(NAME reconstruct_test
  SRCS tests/losses_test.cpp tests/trainer_test.cpp tests/setup_test.cpp
  LINK pugs::reconstruct)
