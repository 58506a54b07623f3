# The simulation library (plant/sim/) and the stored answer of the default open-loop run.
function(plant_test name)
  add_executable(test_plant_${name} ${CMAKE_CURRENT_SOURCE_DIR}/test_plant_${name}.c)
  target_link_libraries(test_plant_${name} PRIVATE plant_sim PkgConfig::CMOCKA PkgConfig::JANSSON m)
  add_test(NAME plant.${name} COMMAND test_plant_${name} ${ARGN})
endfunction()

# CVODE against the exact ZOH, closed forms, energy, reduced against full, static limit.
plant_test(sim ${PLANT_MODELS})
set_tests_properties(plant.sim PROPERTIES FIXTURES_REQUIRED plant_model TIMEOUT 300)

# Every refusal of the model loader (corrupted copies of a generated model.json).
plant_test(model_load ${PLANT_MODELS}/paper)
set_tests_properties(plant.model_load PROPERTIES FIXTURES_REQUIRED plant_model)

# Disturbances, random numbers, sensor noise, ADC, voltage clamp (no model needed).
plant_test(dist)

# The stored-answer regression of the default open-loop run (see the script for how to
# regenerate answers/default_open_loop.csv).
add_test(NAME plant.regression
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_regression.sh $<TARGET_FILE:beamsim> ${PLANT_MODELS}
                 ${CMAKE_CURRENT_SOURCE_DIR}/answers/default_open_loop.csv)
set_tests_properties(plant.regression PROPERTIES FIXTURES_REQUIRED plant_model)
