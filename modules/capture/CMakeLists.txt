# pugs::capture: real captures (issue 11): frames from a video or photos, object masks without a
# learned segmenter (optical axes, PCL RANSAC table plane, GrabCut, visual hull), metric scale
# from an ArUco marker, a known height or the language model's size estimate. PCL templates only in plane.cpp.
pugs_add_module(NAME capture
  SRCS src/plane.cpp src/object.cpp src/capture_scene.cpp src/marker.cpp src/frames.cpp src/size_scale.cpp
  PUBLIC_LINK pugs::io pugs::vlm opencv_core
  PRIVATE_LINK pugs_pcl pcl_segmentation opencv_aruco opencv_imgproc opencv_imgcodecs opencv_videoio
               nlohmann_json::nlohmann_json)

if(TARGET pugs_capture AND PUGS_BUILD_TESTS)
  # The synthetic test capture (docs/capture.md); the tool renders it to a folder for users.
  add_library(pugs_capture_testdata STATIC tests/synthetic_capture.cpp)
  target_include_directories(pugs_capture_testdata PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/tests)
  target_link_libraries(pugs_capture_testdata PUBLIC pugs::io PRIVATE opencv_aruco opencv_imgcodecs)
  add_executable(render_capture_fixture tests/tools/render_capture_fixture.cpp)
  target_link_libraries(render_capture_fixture PRIVATE pugs_capture_testdata opencv_imgcodecs opencv_videoio)
endif()

pugs_add_test(NAME capture_test
  SRCS tests/frames_test.cpp tests/marker_test.cpp tests/object_test.cpp tests/size_scale_test.cpp
  LINK pugs::capture pugs_capture_testdata opencv_aruco opencv_imgcodecs opencv_imgproc opencv_videoio
       nlohmann_json::nlohmann_json)
# bin/pugs_capture and scripts/capture_to_scene.sh: exit codes, messages, no partial output.
pugs_add_test(NAME capture_app_test SRCS tests/app_test.cpp
  LINK pugs::capture pugs_capture_testdata opencv_imgcodecs opencv_videoio nlohmann_json::nlohmann_json)
if(TARGET capture_app_test AND PUGS_BUILD_APPS)
  add_dependencies(capture_app_test pugs_capture_app)
endif()
# The real colmap on the synthetic capture: masks IoU and scale error against the truth, then
# every stage on the scene and the report.
pugs_add_test(NAME capture_colmap_test SRCS tests/colmap_test.cpp
  LINK pugs::capture pugs_capture_testdata opencv_imgcodecs nlohmann_json::nlohmann_json LABELS slow TIMEOUT 900)
if(TARGET capture_colmap_test AND PUGS_BUILD_APPS)
  # pugs_apps (apps/CMakeLists.txt): the test runs every stage on the scene (pugs_run.sh).
  add_dependencies(capture_colmap_test pugs_capture_app pugs_apps)
endif()
