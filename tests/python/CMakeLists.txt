# The smartbeam Python package (tools/python), imported from the build's copy (BUILD/python).
# python.lcmlog:  the pure-Python LCM log reader and the generated types against beamlog's CSV of
#                 the same logs, recorded from the real chain (tools/run_one.sh; lcm-logger and beamrec).
# python.loaders: model.json / gains.json loaders on beamgen's output; refusals name file and key.
# python.crosscheck.scipy / .control: beamgen's c2d, LQR and placed surfaces against scipy
#                 (Debian) and python-control (PyPI only: skipped, exit 77, where not importable
#                 by SMARTBEAM_PYTHON_CONTROL).
set(SMARTBEAM_PYTHON_CONTROL ${SMARTBEAM_PYTHON} CACHE FILEPATH
    "Interpreter of python.crosscheck.control: one that imports python-control (e.g. a venv made with --system-site-packages)")
set(_py ${CMAKE_BINARY_DIR}/python)
if(TARGET beamsim AND TARGET beamctl)
  add_test(NAME python.lcmlog
           COMMAND ${SMARTBEAM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_lcmlog.py ${_py} ${CMAKE_BINARY_DIR} ${PROJECT_SOURCE_DIR})
  set_tests_properties(python.lcmlog PROPERTIES TIMEOUT 300 LABELS python)
endif()
add_test(NAME python.loaders
         COMMAND ${SMARTBEAM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_loaders.py ${_py} $<TARGET_FILE:beamgen> ${PROJECT_SOURCE_DIR})
set_tests_properties(python.loaders PROPERTIES TIMEOUT 300 LABELS python)
foreach(backend IN ITEMS scipy control)
  set(_interp ${SMARTBEAM_PYTHON})
  if(backend STREQUAL "control")
    set(_interp ${SMARTBEAM_PYTHON_CONTROL})
  endif()
  add_test(NAME python.crosscheck.${backend}
           COMMAND ${_interp} ${CMAKE_CURRENT_SOURCE_DIR}/test_crosscheck.py ${backend} ${_py} $<TARGET_FILE:beamgen>
                   ${PROJECT_SOURCE_DIR})
  set_tests_properties(python.crosscheck.${backend} PROPERTIES TIMEOUT 300 LABELS python SKIP_RETURN_CODE 77)
endforeach()
