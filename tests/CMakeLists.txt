# Cross-module and end-to-end tests; unit tests sit beside their module (modules/*/tests).
