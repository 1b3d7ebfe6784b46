# Cross-module and end-to-end tests; unit tests sit beside their module (modules/*/tests).
# They need the io module (skipped in partial builds without it).
if(NOT TARGET pugs::io)
  return()
endif()

# Generator of the shipped COLMAP fixture (tests/data/colmap_cube); not run by the tests.
add_executable(render_colmap_fixture tools/render_colmap_fixture.cpp)
target_link_libraries(render_colmap_fixture PRIVATE pugs::core opencv_imgcodecs)

pugs_add_test(NAME colmap_run_test SRCS colmap_run_test.cpp LINK pugs::io LABELS slow TIMEOUT 600)

pugs_add_test(NAME apps_test SRCS apps_test.cpp LINK pugs::io)
if(TARGET apps_test)
  add_dependencies(apps_test pugs_info pugs_convert)
endif()

# The Snakemake workflow (dry runs) and scripts/pugs_run.sh's option and data checks.
pugs_add_test(NAME pipeline_test SRCS pipeline_test.cpp LINK pugs::io)

pugs_add_test(NAME samples_test SRCS samples_test.cpp
  LINK pugs::io nlohmann_json::nlohmann_json opencv_imgcodecs)
pugs_add_test(NAME samples_volume_test SRCS samples_volume_test.cpp
  LINK pugs::io CGAL::CGAL nlohmann_json::nlohmann_json)

# The README's app reference is generated from each app's --help-md: fail when it is stale.
if(NOT PUGS_MODULES AND PUGS_BUILD_APPS)
  add_test(NAME readme_apps_section_is_current
    COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/gen_app_docs.sh ${PROJECT_BINARY_DIR} --check)
  set_tests_properties(readme_apps_section_is_current PROPERTIES LABELS unit)
endif()
