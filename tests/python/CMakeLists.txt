# The smartbeam Python package (tools/python), imported from the build's copy (BUILD/python).
# python.lcmlog:  the pure-Python LCM log reader and the generated types against beamlog's CSV of
#                 the same logs, recorded from the real chain (tools/run_one.sh; lcm-logger and beamrec).
# python.loaders: model.json / gains.json loaders on beamgen's output; refusals name file and key.
set(_py ${CMAKE_BINARY_DIR}/python)
if(TARGET beamsim AND TARGET beamctl)
  add_test(NAME python.lcmlog
           COMMAND ${SMARTBEAM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_lcmlog.py ${_py} ${CMAKE_BINARY_DIR} ${PROJECT_SOURCE_DIR})
  set_tests_properties(python.lcmlog PROPERTIES TIMEOUT 300 LABELS python)
endif()
add_test(NAME python.loaders
         COMMAND ${SMARTBEAM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_loaders.py ${_py} $<TARGET_FILE:beamgen> ${PROJECT_SOURCE_DIR})
set_tests_properties(python.loaders PROPERTIES TIMEOUT 300 LABELS python)
