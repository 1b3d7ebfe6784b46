# One pugs_<verb> program per pipeline stage (see docs/architecture.md).
pugs_add_app(NAME pugs_vlm SRCS pugs_vlm.cpp LINK pugs::vlm)
pugs_add_app(NAME pugs_info SRCS pugs_info.cpp LINK pugs::io nlohmann_json::nlohmann_json)
pugs_add_app(NAME pugs_convert SRCS pugs_convert.cpp LINK pugs::io)
pugs_add_app(NAME pugs_reconstruct SRCS pugs_reconstruct.cpp LINK pugs::reconstruct)
pugs_add_app(NAME pugs_volume SRCS pugs_volume.cpp LINK pugs::volume)
pugs_add_app(NAME pugs_eval SRCS pugs_eval.cpp LINK pugs::eval pugs::io)
