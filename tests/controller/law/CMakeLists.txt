# The law and its gain table (controller/law/).

# Hand-computed values on a tiny in-test table: needs no generator output.
controller_test(law)

# Closed loop on the generated tables: bounds, reaching phase, saturation, re-arming.
controller_test(closed_loop ${CTL_TABLES})
set_tests_properties(controller.closed_loop PROPERTIES FIXTURES_REQUIRED controller_tables)

# Every refusal of the loader.
controller_test(gains_load ${CTL_TABLES} ${CMAKE_CURRENT_BINARY_DIR}/scratch)
set_tests_properties(controller.gains_load PROPERTIES FIXTURES_REQUIRED controller_tables)
