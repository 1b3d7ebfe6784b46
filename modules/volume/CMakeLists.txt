# pugs::volume: Gaussian volume integration and mass (the paper's), the OpenVDB occupancy
# cross-check and CGAL hull references (issue 9). OpenVDB lives only in occupancy.cpp and CGAL
# only in hull.cpp (the two slow TUs, listed first so they start first).
# The report (mass_report.cpp) uses pugs::vlm's SHA-256 and base64 and OpenCV's PNG encoder.
# The observed free space renders depth through pugs::filters, which the top level adds after
# the modules; its own requirements (raster_pcl, vlm) are checked here instead.
if(NOT TARGET OpenVDB::openvdb OR NOT TARGET CGAL::CGAL OR NOT TARGET pugs::vlm OR NOT TARGET pugs::raster_pcl)
  message(WARNING "pugs: skipping pugs_volume: needs OpenVDB, CGAL (libopenvdb-dev, libcgal-dev) and the vlm and raster modules")
  return()
endif()
pugs_add_module(NAME volume
  SRCS src/occupancy.cpp src/hull.cpp src/mass_report.cpp src/gaussian_integration.cpp src/volume_report.cpp
       src/carving.cpp src/thickness.cpp src/grasp.cpp
  PUBLIC_LINK pugs::io
  PRIVATE_LINK OpenVDB::openvdb CGAL::CGAL nlohmann_json::nlohmann_json TBB::tbb pugs::vlm pugs::filters opencv_imgcodecs
               opencv_imgproc)

pugs_add_test(NAME volume_test
  SRCS tests/gaussian_integration_test.cpp tests/occupancy_test.cpp tests/report_test.cpp
       tests/thickness_test.cpp tests/mass_report_test.cpp tests/grasp_test.cpp
  LINK pugs::volume nlohmann_json::nlohmann_json opencv_imgcodecs)
# Runs bin/pugs_volume (skips if the app is not built).
pugs_add_test(NAME volume_app_test SRCS tests/app_test.cpp
  LINK pugs::volume nlohmann_json::nlohmann_json)
if(TARGET volume_app_test AND PUGS_BUILD_APPS)
  add_dependencies(volume_app_test pugs_volume_app)
endif()
pugs_add_test(NAME volume_samples_test SRCS tests/samples_test.cpp
  LINK pugs::volume nlohmann_json::nlohmann_json LABELS slow TIMEOUT 900)
