# Formats (PCD, 3DGS PLY, .splat, COLMAP, transforms.json, ABO-500) and images.
# Ordered by compile time: pcd_io.cpp instantiates PCL's PCD templates.
pugs_add_module(NAME io
  SRCS src/pcd_io.cpp src/scene.cpp src/colmap.cpp src/ply_io.cpp src/gaussian_io.cpp
       src/image.cpp src/camera.cpp src/mesh_io.cpp src/mesh.cpp
  PUBLIC_LINK pugs::core opencv_core
  PRIVATE_LINK nlohmann_json::nlohmann_json opencv_imgcodecs opencv_imgproc opencv_calib3d)

pugs_add_test(NAME io_test
  SRCS tests/gaussian_io_test.cpp tests/colmap_test.cpp tests/scene_test.cpp tests/image_test.cpp
       tests/mesh_test.cpp
  LINK pugs::io nlohmann_json::nlohmann_json opencv_imgcodecs opencv_imgproc)
