# Robust performance (docs/design/timing.md): the shipped table at +-200 V driving perturbed
# full-order beams (face stiffness x0.95 / x1.05, face density x1.05, Rayleigh beta x0.5, stiffness
# x0.9 / x1.1) and the nominal one, each against its own open loop, in lockstep with the exact ZOH
# (deterministic): real beamctl + beamsim pairs through tools/run_one.sh, judged on the report's
# summary (test_robust.py states the criteria).
if(TARGET beamsim AND TARGET beamctl)
  add_test(NAME robust.performance
           COMMAND ${SMARTBEAM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_robust.py ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR})
  set_tests_properties(robust.performance PROPERTIES TIMEOUT 600)
endif()
