# Controller tests (cmocka). Gain tables made by beamgen at test time (fixture controller_tables)
# so that the tests always see what the current generator writes: default and nolimit from the
# shipped (verified) configuration (latched one period later, latch_periods 1), default_latch0 the
# same design latched at the boundary (latch_periods 0); siso, siso_nolimit and paper from the
# paper's design (latch_periods 0)
# (tools/config/beam-paper.toml, written with --allow-unverified: these tables test the law and the
# loader, not a deployment; no SISO design of the shipped beam passes verification, and with its 6
# modes one sensor does not even observe the state). paper has the fixed shape (n 6, N 10, p 2)
# whose dimensions the loader test's messages name. default and nolimit are latched one period
# later (the shipped latch_periods 1); default_latch0 and nolimit_latch0 are the same design made for
# the period boundary (latch_periods 0), as are the paper's tables.

set(CTL_TABLES ${CMAKE_CURRENT_BINARY_DIR}/tables)
foreach(variant IN ITEMS default siso nolimit siso_nolimit paper default_latch0 nolimit_latch0)
  set(_args)
  if(variant MATCHES "siso|paper")
    list(APPEND _args --config ${PROJECT_SOURCE_DIR}/tools/config/beam-paper.toml --allow-unverified)
  endif()
  if(variant MATCHES "siso")
    list(APPEND _args --set control.structure=siso)
  endif()
  if(variant MATCHES "nolimit")
    list(APPEND _args --set control.voltage_limit_v=inf)
  endif()
  if(variant MATCHES "latch0") # the shipped design latched at the period boundary (latch_periods 0)
    list(APPEND _args --set control.latch_periods=0)
  endif()
  add_test(NAME controller.tables.${variant}
           COMMAND $<TARGET_FILE:beamgen> --quiet --out ${CTL_TABLES}/${variant} ${_args})
  set_tests_properties(controller.tables.${variant} PROPERTIES FIXTURES_SETUP controller_tables)
endforeach()

# controller_test(NAME ARGS...): test_controller_NAME.c of the calling folder (law/, service/), with
# the law, its loader, cmocka and tests/controller/ctl_test_util.h.
function(controller_test name)
  add_executable(test_controller_${name} ${CMAKE_CURRENT_SOURCE_DIR}/test_controller_${name}.c)
  target_link_libraries(test_controller_${name} PRIVATE controller_law controller_gains_load
                        PkgConfig::CMOCKA PkgConfig::JANSSON m)
  target_include_directories(test_controller_${name} PRIVATE ${PROJECT_SOURCE_DIR}/tests/controller)
  add_test(NAME controller.${name} COMMAND test_controller_${name} ${ARGN})
endfunction()

add_subdirectory(law)
add_subdirectory(service)
