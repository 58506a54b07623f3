set(_beamgen_tests test_element test_beam test_discrete test_bounds)
foreach(t IN LISTS _beamgen_tests)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${t}.cpp)
    add_executable(${t} ${t}.cpp)
    target_link_libraries(${t} PRIVATE beamgen_core PkgConfig::CMOCKA)
    target_compile_definitions(${t} PRIVATE SMARTBEAM_FIXTURE_CONFIG="${PROJECT_SOURCE_DIR}/tools/config/beam-paper.toml")
    add_test(NAME beamgen.${t} COMMAND ${t})
  endif()
endforeach()

add_test(NAME beamgen.bad_configurations
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_badconfig.sh $<TARGET_FILE:beamgen>
                 ${PROJECT_SOURCE_DIR}/tools/config/beam.toml)

# Verification: the default passes, the paper's design is refused (and written only when allowed),
# and every radius matches the growth of an independently simulated closed loop (check_radius.py).
add_test(NAME beamgen.verify
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_verify.sh $<TARGET_FILE:beamgen>
                 ${PROJECT_SOURCE_DIR}/tools/config)

# The outputs: the pair replaced together or not at all (a file-size limit on the second file),
# planted links and FIFOs at the old temporary names, and gains_sha256 (recomputed independently,
# checked by beamctl, pinned with --expect-gains).
if(TARGET beamctl)
  add_test(NAME beamgen.outputs
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_outputs.sh $<TARGET_FILE:beamgen> $<TARGET_FILE:beamctl>)
  set_tests_properties(beamgen.outputs PROPERTIES TIMEOUT 300 LABELS faults)
endif()
