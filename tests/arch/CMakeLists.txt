# Architecture checks on the source tree (no build output needed), with Debian's python3 and its
# standard library only; -B: no __pycache__ written into the source tree.
# arch.layers:     each #include of production code goes down the layers (check_layers.py's table:
#                  runtime < wire < law < controller / plant / beamlog; beamgen sees runtime only).
# arch.duplicates: no block of six or more normalised lines appears twice in production code.
# *.selftest:      each checker against synthetic trees: it finds what it must, and only that.
foreach(check IN ITEMS layers duplicates)
  add_test(NAME arch.${check}.selftest
           COMMAND ${SMARTBEAM_PYTHON} -B ${CMAKE_CURRENT_SOURCE_DIR}/check_${check}.py --self-test)
  add_test(NAME arch.${check}
           COMMAND ${SMARTBEAM_PYTHON} -B ${CMAKE_CURRENT_SOURCE_DIR}/check_${check}.py ${PROJECT_SOURCE_DIR})
  set_tests_properties(arch.${check}.selftest arch.${check} PROPERTIES TIMEOUT 60 LABELS arch)
endforeach()
