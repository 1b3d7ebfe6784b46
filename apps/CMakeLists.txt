# One pugs_<verb> program per pipeline stage (see docs/architecture.md).
pugs_add_app(NAME pugs_vlm SRCS pugs_vlm.cpp LINK pugs::vlm)
