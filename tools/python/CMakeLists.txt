# The smartbeam Python package (tools/python/smartbeam, pyproject.toml beside it) and its message
# types. The types are kept generated in the tree (tools/python/smartbeam/lcmtypes/: lcm-gen
# --python of lcmtypes/*.lcm, made by tools/python/gen_lcmtypes.sh; the test python.lcmtypes
# checks that they are current), so that `pip install tools/python` needs neither CMake nor
# lcm-gen (docs/python.md). At build time the package is copied to ${CMAKE_BINARY_DIR}/python/
# with the generated smartbeam/_version.py (the generated modules import only struct and io: no
# lcm Python module is needed). The build folder is then importable as it stands:
# PYTHONPATH=BUILD/python, or `. BUILD/smartbeam-env.sh`. `cmake --install` puts the same tree
# into SMARTBEAM_PYTHON_INSTALL_DIR (below the prefix) and the commands into bin/.
set(SMARTBEAM_PYTHON /usr/bin/python3 CACHE FILEPATH
    "Python interpreter of the report, the Python tests and the installed commands (Debian's: numpy, matplotlib)")
execute_process(COMMAND ${SMARTBEAM_PYTHON} -c "import sys; print('%d.%d' % sys.version_info[:2])"
                OUTPUT_VARIABLE _py_ver OUTPUT_STRIP_TRAILING_WHITESPACE RESULT_VARIABLE _py_rc)
if(NOT _py_rc EQUAL 0)
  message(FATAL_ERROR "SMARTBEAM_PYTHON=${SMARTBEAM_PYTHON} does not run (tools/install_deps.sh installs python3)")
endif()
# Debian's python3 searches /usr/local/lib/python3.X/dist-packages and /usr/lib/python3/dist-packages.
if(CMAKE_INSTALL_PREFIX STREQUAL "/usr")
  set(_py_dest lib/python3/dist-packages)
else()
  set(_py_dest lib/python${_py_ver}/dist-packages)
endif()
set(SMARTBEAM_PYTHON_INSTALL_DIR ${_py_dest} CACHE STRING
    "Where cmake --install puts the smartbeam package, relative to the prefix")

set(py_out ${CMAKE_BINARY_DIR}/python)
file(GLOB PY_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/smartbeam/*.py)
file(GLOB PY_TYPE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/smartbeam/lcmtypes/*.py)
set(py_copies "")
foreach(src IN LISTS PY_SOURCES PY_TYPE_SOURCES ITEMS ${CMAKE_CURRENT_SOURCE_DIR}/pyproject.toml)
  file(RELATIVE_PATH rel ${CMAKE_CURRENT_SOURCE_DIR} ${src})
  add_custom_command(OUTPUT ${py_out}/${rel}
                     COMMAND ${CMAKE_COMMAND} -E copy ${src} ${py_out}/${rel}
                     DEPENDS ${src} VERBATIM)
  list(APPEND py_copies ${py_out}/${rel})
endforeach()

# An environment for the build tree: . BUILD/smartbeam-env.sh
file(GENERATE OUTPUT ${CMAKE_BINARY_DIR}/smartbeam-env.sh CONTENT
"# Source this file (. ${CMAKE_BINARY_DIR}/smartbeam-env.sh): the smartbeam Python package of this build.
export PYTHONPATH=\"${py_out}\${PYTHONPATH:+:\$PYTHONPATH}\"
")
add_custom_target(smartbeam_python ALL DEPENDS ${py_copies})
add_dependencies(smartbeam_python smartbeam_version_h) # smartbeam/_version.py (tools/version.cmake)

# Installed: the package, its types, and the commands (each finds the package beside its prefix,
# whether or not that folder is on the interpreter's path).
install(FILES ${PY_SOURCES} ${py_out}/smartbeam/_version.py DESTINATION ${SMARTBEAM_PYTHON_INSTALL_DIR}/smartbeam)
install(FILES ${PY_TYPE_SOURCES} DESTINATION ${SMARTBEAM_PYTHON_INSTALL_DIR}/smartbeam/lcmtypes)
foreach(cmd IN ITEMS report:report lcmlog:log study:study)
  string(REPLACE ":" ";" _pair ${cmd})
  list(GET _pair 0 _mod)
  list(GET _pair 1 _name)
  set(_script ${CMAKE_CURRENT_BINARY_DIR}/smartbeam-${_name})
  file(GENERATE OUTPUT ${_script} CONTENT
"#!${SMARTBEAM_PYTHON}
# smartbeam-${_name}: python3 -m smartbeam.${_mod} of this installation (cmake --install).
import os, sys
sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.realpath(__file__))), '${SMARTBEAM_PYTHON_INSTALL_DIR}'))
from smartbeam.${_mod} import main
sys.exit(main())
")
  install(PROGRAMS ${_script} DESTINATION ${CMAKE_INSTALL_BINDIR})
endforeach()
# the pages depend on the sources too: the target alone orders them, and a new option would not reach them
smartbeam_script_man(smartbeam-report "the smartbeam report: plots, summary.json and report.md of runs"
                     DEPENDS smartbeam_python ${PY_SOURCES} COMMAND env PYTHONPATH=${py_out} ${SMARTBEAM_PYTHON} -m smartbeam.report)
smartbeam_script_man(smartbeam-log "list or dump the messages of a smartbeam LCM log"
                     DEPENDS smartbeam_python ${PY_SOURCES} COMMAND env PYTHONPATH=${py_out} ${SMARTBEAM_PYTHON} -m smartbeam.lcmlog)
smartbeam_script_man(smartbeam-study "a design study of the smart beam: patches, sensors, voltage, design knobs"
                     DEPENDS smartbeam_python ${PY_SOURCES} COMMAND env PYTHONPATH=${py_out} ${SMARTBEAM_PYTHON} -m smartbeam.study)
