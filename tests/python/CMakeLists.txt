# The smartbeam Python package (tools/python), imported from the build's copy (BUILD/python).
# python.lcmlog:  the pure-Python LCM log reader, its arrays (lcmlog.to_arrays) and the generated
#                 types against beamlog's CSV of the same logs, recorded from the real chain
#                 (tools/run_one.sh; lcm-logger and beamrec).
# python.loaders: model.json / gains.json loaders on beamgen's output; refusals name file and key;
#                 the repr of Model and Gains.
# python.lcmtypes: the types kept in the tree (tools/python/smartbeam/lcmtypes/) are lcm-gen
#                 --python's of lcmtypes/*.lcm, byte for byte (tools/python/gen_lcmtypes.sh --check).
# python.pip_install: pip install tools/python, and -e, from a copy of the source folder into a
#                 scratch venv, offline and without CMake; the installed package imports and runs.
# python.crosscheck.scipy / .control: beamgen's c2d, LQR and placed surfaces, and Model/Gains
#                 to_scipy() / to_control(), against scipy (Debian) and python-control (PyPI).
# python.notebook: the example notebook (tools/python/examples/) executed headless by nbconvert
#                 on a run that the test makes.
# python-control, nbconvert and the IPython kernel come from PyPI into the project's .venv
# (tools/install_deps.sh, pins in tools/python/requirements-venv.txt); the tests that need them
# run with its interpreter, and report themselves skipped (exit 77, the reason in their output)
# where it lacks them.
set(_venv_python ${PROJECT_SOURCE_DIR}/.venv/bin/python3)
foreach(_what IN ITEMS CONTROL NOTEBOOK)
  set(SMARTBEAM_PYTHON_${_what} "" CACHE FILEPATH
      "Interpreter of the tests that need PyPI packages (python.crosscheck.control, python.notebook): empty for the project's .venv/bin/python3 (tools/install_deps.sh) where it exists, else SMARTBEAM_PYTHON")
  # SMARTBEAM_PYTHON itself counts as empty: it was the default of SMARTBEAM_PYTHON_CONTROL in
  # the cache of a build folder made before .venv, and it has no python-control.
  if(SMARTBEAM_PYTHON_${_what} AND NOT SMARTBEAM_PYTHON_${_what} STREQUAL SMARTBEAM_PYTHON)
    set(_py_${_what} ${SMARTBEAM_PYTHON_${_what}})
  elseif(EXISTS ${_venv_python})
    set(_py_${_what} ${_venv_python})
  else()
    set(_py_${_what} ${SMARTBEAM_PYTHON})
  endif()
endforeach()
message(STATUS "Python tests: ${SMARTBEAM_PYTHON}; python-control: ${_py_CONTROL}; notebook: ${_py_NOTEBOOK}")
set(_py ${CMAKE_BINARY_DIR}/python)
if(TARGET beamsim AND TARGET beamctl)
  add_test(NAME python.lcmlog
           COMMAND ${SMARTBEAM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_lcmlog.py ${_py} ${CMAKE_BINARY_DIR} ${PROJECT_SOURCE_DIR})
  set_tests_properties(python.lcmlog PROPERTIES TIMEOUT 300 LABELS python)
  add_test(NAME python.notebook
           COMMAND ${_py_NOTEBOOK} ${CMAKE_CURRENT_SOURCE_DIR}/test_notebook.py ${_py} ${CMAKE_BINARY_DIR} ${PROJECT_SOURCE_DIR})
  set_tests_properties(python.notebook PROPERTIES TIMEOUT 300 LABELS python SKIP_RETURN_CODE 77)
endif()
add_test(NAME python.loaders
         COMMAND ${SMARTBEAM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_loaders.py ${_py} $<TARGET_FILE:beamgen> ${PROJECT_SOURCE_DIR})
set_tests_properties(python.loaders PROPERTIES TIMEOUT 300 LABELS python)
add_test(NAME python.lcmtypes COMMAND env LCM_GEN=${LCM_GEN} bash ${PROJECT_SOURCE_DIR}/tools/python/gen_lcmtypes.sh --check)
set_tests_properties(python.lcmtypes PROPERTIES TIMEOUT 60 LABELS python SKIP_RETURN_CODE 77)
add_test(NAME python.pip_install
         COMMAND ${SMARTBEAM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_pip_install.py ${PROJECT_SOURCE_DIR})
set_tests_properties(python.pip_install PROPERTIES TIMEOUT 300 LABELS python SKIP_RETURN_CODE 77)
foreach(backend IN ITEMS scipy control)
  set(_interp ${SMARTBEAM_PYTHON})
  if(backend STREQUAL "control")
    set(_interp ${_py_CONTROL})
  endif()
  add_test(NAME python.crosscheck.${backend}
           COMMAND ${_interp} ${CMAKE_CURRENT_SOURCE_DIR}/test_crosscheck.py ${backend} ${_py} $<TARGET_FILE:beamgen>
                   ${PROJECT_SOURCE_DIR})
  set_tests_properties(python.crosscheck.${backend} PROPERTIES TIMEOUT 300 LABELS python SKIP_RETURN_CODE 77)
endforeach()
