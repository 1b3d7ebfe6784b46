# CPU differentiable Gaussian rasterizer. The tile kernels are built twice with wider ISA flags
# (AVX2+FMA, AVX-512) and picked at run time; everything else stays at the project level.
pugs_add_module(NAME raster
  SRCS src/types.cpp src/rasterizer.cpp src/image_loss.cpp src/adam.cpp
  PUBLIC_LINK TBB::tbb Threads::Threads)
if(TARGET pugs_raster)
  # pugs/core/parallel.h only (header-only: TBB and std::thread); pugs::core itself would
  # bring PCL, which the rasterizer does not need.
  target_include_directories(pugs_raster PRIVATE ${PROJECT_SOURCE_DIR}/modules/core/include)
endif()
pugs_add_simd_sources(TARGET pugs_raster LEVEL avx2 SRCS src/tile_kernels_avx2.cpp)
pugs_add_simd_sources(TARGET pugs_raster LEVEL avx512 SRCS src/tile_kernels_avx512.cpp)

pugs_add_test(NAME raster_test
  SRCS tests/reference_renderer.cpp tests/raster_forward_test.cpp
       tests/raster_gradient_test.cpp tests/raster_robustness_test.cpp
       tests/image_loss_test.cpp tests/raster_pixel_weights_test.cpp
  LINK pugs::raster)


# Conversion from/to the PCL Gaussian cloud, kept out of pugs::raster so that the rasterizer
# itself needs neither PCL nor Eigen.
if(TARGET pugs::io)
  pugs_add_module(NAME raster_pcl SRCS src/gaussian_cloud.cpp
    PUBLIC_LINK pugs::raster pugs::core pugs::io)
  pugs_add_test(NAME raster_pcl_test SRCS tests/gaussian_cloud_test.cpp LINK pugs::raster_pcl)
  # The training-step benchmark loads its views through pugs::io.
  pugs_add_benchmark(NAME bench_raster SRCS bench/bench_raster.cpp LINK pugs::raster_pcl)
endif()
