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
    set_tests_properties(cloop.lockstep.${c} PROPERTIES TIMEOUT 300 LABELS cloop)
  endforeach()
endif()
