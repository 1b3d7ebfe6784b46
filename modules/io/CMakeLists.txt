# Formats (PCD, 3DGS PLY, .splat, COLMAP, transforms.json, ABO-500), images, and ONNX models
# through OpenCV DNN (with the operators Debian's OpenCV lacks).
# Ordered by compile time: pcd_io.cpp instantiates PCL's PCD templates.
pugs_add_module(NAME io
  SRCS src/pcd_io.cpp src/scene.cpp src/colmap.cpp src/ply_io.cpp src/gaussian_io.cpp
       src/image.cpp src/camera.cpp src/mesh_io.cpp src/mesh.cpp src/onnx_model.cpp
  PUBLIC_LINK pugs::core opencv_core opencv_dnn
  PRIVATE_LINK nlohmann_json::nlohmann_json opencv_imgcodecs opencv_imgproc opencv_calib3d)
pugs_add_simd_sources(TARGET pugs_io LEVEL avx2 SRCS src/layer_kernels_avx2.cpp)
pugs_add_simd_sources(TARGET pugs_io LEVEL avx512 SRCS src/layer_kernels_avx512.cpp)
pugs_add_simd_sources(TARGET pugs_io LEVEL avx512bf16 SRCS src/layer_kernels_avx512bf16.cpp)

pugs_add_test(NAME io_test
  SRCS tests/gaussian_io_test.cpp tests/colmap_test.cpp tests/scene_test.cpp tests/image_test.cpp
       tests/mesh_test.cpp tests/onnx_model_test.cpp
  LINK pugs::io nlohmann_json::nlohmann_json opencv_imgcodecs opencv_imgproc)
# One ONNX forward through OpenCV DNN (scripts/bench.sh --onnx-model).
pugs_add_benchmark(NAME bench_onnx SRCS bench/bench_onnx.cpp LINK pugs::io)
