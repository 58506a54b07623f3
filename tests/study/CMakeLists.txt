# The design study (smartbeam.study). Label: study.
# study.engines: a small sweep (small.toml) serially and on a two-worker Dask local cluster, identical
#                tables (test_study.py). Dask distributed comes from PyPI into the project's .venv
#                (tools/install_deps.sh, pinned in tools/python/requirements-venv.txt): the test runs
#                with its interpreter, and reports itself skipped (exit 77) where it lacks dask.
set(_study_python ${SMARTBEAM_PYTHON})
if(EXISTS ${PROJECT_SOURCE_DIR}/.venv/bin/python3)
  set(_study_python ${PROJECT_SOURCE_DIR}/.venv/bin/python3)
endif()
if(TARGET beamloop AND TARGET beamgen)
  add_test(NAME study.engines COMMAND ${_study_python} ${CMAKE_CURRENT_SOURCE_DIR}/test_study.py ${CMAKE_BINARY_DIR}
                                      ${PROJECT_SOURCE_DIR})
  set_tests_properties(study.engines PROPERTIES TIMEOUT 300 LABELS study SKIP_RETURN_CODE 77)
endif()
