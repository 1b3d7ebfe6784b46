# CPU 3D Gaussian Splatting training with the PUGS/PGSR geometry regularisers.
pugs_add_module(NAME reconstruct
  SRCS src/trainer.cpp src/setup.cpp src/evaluation.cpp src/losses.cpp
  PUBLIC_LINK pugs::raster pugs::raster_pcl pugs::io pugs::core
    nlohmann_json::nlohmann_json opencv_core opencv_imgproc opencv_imgcodecs)

pugs_add_test(NAME reconstruct_test
  SRCS tests/losses_test.cpp tests/trainer_test.cpp tests/setup_test.cpp
  LINK pugs::reconstruct)
