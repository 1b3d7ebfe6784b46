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
  # The apps it runs, where they are built (PUGS_BUILD_APPS, PUGS_MODULES); it skips the others.
  foreach(app pugs_info pugs_convert pugs_reconstruct)
    if(TARGET ${app})
      add_dependencies(apps_test ${app})
    endif()
  endforeach()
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

# Hardening (issue 12, docs/reliability.md): the bad-input corpus (tests/bad_inputs/cases.json)
# run against the apps, and bit-identical reruns of the stage apps.
set(pugs_hardening_apps pugs_info pugs_convert pugs_vlm_app pugs_volume_app pugs_eval_app pugs_reconstruct_app
  pugs_masks_app pugs_region_features pugs_segment pugs_sources pugs_clip_app pugs_propagate)
pugs_add_test(NAME bad_inputs_test SRCS bad_inputs_test.cpp LINK pugs::io nlohmann_json::nlohmann_json)
pugs_add_test(NAME reproducibility_test SRCS reproducibility_test.cpp LINK pugs::io nlohmann_json::nlohmann_json)
foreach(test bad_inputs_test reproducibility_test)
  if(TARGET ${test})
    foreach(app IN LISTS pugs_hardening_apps)
      if(TARGET ${app})
        add_dependencies(${test} ${app})
      endif()
    endforeach()
  endif()
endforeach()
