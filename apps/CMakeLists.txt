# One pugs_<verb> program per pipeline stage (see docs/architecture.md).
