# The main job end to end, short (needs the plant, the controller and the report).
if(TARGET beamsim AND TARGET beamctl)
  add_test(NAME demo.end_to_end COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_demo.sh ${PROJECT_SOURCE_DIR}
                                        ${CMAKE_BINARY_DIR})
  set_tests_properties(demo.end_to_end PROPERTIES TIMEOUT 600)
endif()
