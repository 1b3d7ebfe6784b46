# One pugs_<verb> program per pipeline stage (see docs/architecture.md).
pugs_add_app(NAME pugs_vlm SRCS pugs_vlm.cpp LINK pugs::vlm)
pugs_add_app(NAME pugs_info SRCS pugs_info.cpp LINK pugs::io nlohmann_json::nlohmann_json)
pugs_add_app(NAME pugs_convert SRCS pugs_convert.cpp LINK pugs::io)
pugs_add_app(NAME pugs_reconstruct SRCS pugs_reconstruct.cpp LINK pugs::reconstruct)
pugs_add_app(NAME pugs_volume SRCS pugs_volume.cpp LINK pugs::volume)
pugs_add_app(NAME pugs_eval SRCS pugs_eval.cpp LINK pugs::eval pugs::io)

# Stages being written this session: each is registered once its source lands (these guards
# go when every stage is in).
macro(pugs_add_app_if_present name)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${name}.cpp)
    pugs_add_app(NAME ${name} SRCS ${name}.cpp ${ARGN})
  endif()
endmacro()
pugs_add_app_if_present(pugs_masks LINK pugs::masks)
pugs_add_app_if_present(pugs_region_features LINK pugs::region nlohmann_json::nlohmann_json)
pugs_add_app_if_present(pugs_segment LINK pugs::region pugs::eval nlohmann_json::nlohmann_json)
pugs_add_app_if_present(pugs_sources LINK pugs::filters)
pugs_add_app_if_present(pugs_clip LINK pugs::clip)
pugs_add_app_if_present(pugs_propagate LINK pugs::filters)
pugs_add_app_if_present(pugs_capture LINK pugs::capture)

# `pugs_apps`: every program above (scripts/run_sample.sh builds just these).
get_property(_pugs_app_targets GLOBAL PROPERTY PUGS_APP_TARGETS)
add_custom_target(pugs_apps)
if(_pugs_app_targets)
  add_dependencies(pugs_apps ${_pugs_app_targets})
endif()
