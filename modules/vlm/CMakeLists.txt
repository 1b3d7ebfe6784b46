# pugs::vlm — vision-language material and pure-volume proposal (issue 7).
# The prompts and the material table stay plain files (the source of truth); they are
# embedded into the library at configure time so the programs need no data path.
file(GLOB vlm_prompt_files CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/prompts/*.txt)
list(SORT vlm_prompt_files)
set(vlm_table_file ${CMAKE_CURRENT_SOURCE_DIR}/data/materials_table.json)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${vlm_prompt_files} ${vlm_table_file})
file(READ ${vlm_table_file} PUGS_VLM_TABLE_TEXT)
set(PUGS_VLM_PROMPT_ENTRIES "")
foreach(prompt_file IN LISTS vlm_prompt_files)
  get_filename_component(prompt_version ${prompt_file} NAME_WE)
  file(READ ${prompt_file} prompt_text)
  string(APPEND PUGS_VLM_PROMPT_ENTRIES
         "    {\"${prompt_version}\", R\"pugs_embed(${prompt_text})pugs_embed\"},\n")
endforeach()
configure_file(src/embedded_data.h.in ${CMAKE_CURRENT_BINARY_DIR}/generated/pugs_vlm_embedded_data.h @ONLY)

pugs_add_module(NAME vlm
  SRCS src/answer_parser.cpp src/chat_client.cpp src/view_selection.cpp src/vlm_stage.cpp
       src/material_table.cpp src/prompts.cpp src/answer_cache.cpp src/materials.cpp
       src/encoding.cpp
  PUBLIC_LINK pugs::core
  PRIVATE_LINK CURL::libcurl nlohmann_json::nlohmann_json opencv_core opencv_imgcodecs
               opencv_imgproc Threads::Threads)
if(TARGET pugs_vlm)
  target_include_directories(pugs_vlm PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)
endif()

pugs_add_test(NAME vlm_test
  SRCS tests/answer_parser_test.cpp tests/encoding_test.cpp tests/material_table_test.cpp
       tests/prompts_test.cpp
       tests/view_selection_test.cpp tests/chat_client_test.cpp tests/vlm_stage_test.cpp
  LINK pugs::vlm nlohmann_json::nlohmann_json opencv_core opencv_imgcodecs opencv_imgproc
       Threads::Threads)

# Inputs fuzz_answer found (fuzz/regressions/answer_*): its own program so that a parser that
# hangs again fails by the short TIMEOUT (the hang guard; no timing asserts).
pugs_add_test(NAME vlm_answer_regression_test SRCS tests/answer_regression_test.cpp
  LINK pugs::vlm TIMEOUT 10)
