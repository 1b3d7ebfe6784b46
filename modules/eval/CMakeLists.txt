# Mass-estimation metrics (ADE, ALDE, APE, MnRE) and their tables; the adjusted Rand index.
pugs_add_module(NAME eval
  SRCS src/metrics.cpp src/report.cpp src/adjusted_rand.cpp
  PUBLIC_LINK pugs::core
  PRIVATE_LINK pugs::io nlohmann_json::nlohmann_json)

pugs_add_test(NAME eval_test SRCS tests/metrics_test.cpp tests/adjusted_rand_test.cpp LINK pugs::eval pugs::io)
