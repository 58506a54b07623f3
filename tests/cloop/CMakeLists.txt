# The closed loop in one process (tools/cloop). Labels: cloop.
# cloop.lockstep.CASE: beamloop against beamctl + beamsim in lockstep over shm:// on the same table
#                      (test_lockstep.sh): commands, fine-grid tip and sensor samples bit for bit;
#                      CASE default (latched one period later, full model, +-200 V), latch0 (latched
#                      at the boundary, reduced model, sensor noise), siso (the paper's SISO design).
# cloop.reference:     the bang-bang reference against the closed form of one undamped mode and
#                      against an independent simulation (numpy) of the full plant (test_reference.py).
if(TARGET beamloop AND TARGET beamsim AND TARGET beamctl AND TARGET beamrec AND TARGET beamlog)
  foreach(c IN ITEMS default latch0 siso)
    add_test(NAME cloop.lockstep.${c}
             COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_lockstep.sh ${PROJECT_SOURCE_DIR} ${CMAKE_BINARY_DIR} ${c})
    set_tests_properties(cloop.lockstep.${c} PROPERTIES TIMEOUT 600 LABELS cloop SKIP_RETURN_CODE 77)
  endforeach()
endif()
if(TARGET beamloop AND TARGET beamgen)
  add_test(NAME cloop.reference COMMAND ${SMARTBEAM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_reference.py ${CMAKE_BINARY_DIR})
  set_tests_properties(cloop.reference PROPERTIES TIMEOUT 300 LABELS cloop)
endif()
# cloop.report: the report of real runs (run_one.sh) on the fine grid, with the bound and the realised fractions.
if(TARGET beamloop AND TARGET beamsim AND TARGET beamctl AND TARGET beamlog AND TARGET beambridge)
  add_test(NAME cloop.report COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_report.sh ${PROJECT_SOURCE_DIR} ${CMAKE_BINARY_DIR})
  set_tests_properties(cloop.report PROPERTIES TIMEOUT 300 LABELS cloop)
endif()
