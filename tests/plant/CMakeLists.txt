# Plant tests. Models are made by beamgen at test time (fixture plant_model), so the tests always
# see what the current generator writes:
#   model           the shipped configuration
#   model_undamped  Rayleigh alpha = beta = 0 (energy conservation)
#   model_nofull    full matrices not written (only the reduced model is available)
#   model_sparse    sparse eigensolver: full matrices but no full.zoh
#   model_siso      SISO structure (m = p = 1), from the paper's configuration
# model_undamped, model_siso and paper/ are written with --allow-unverified: they test the
# simulator and the loader, not a deployment (no design keeps the undamped full-order beam's loop below the radius limit, and
# one sensor does not observe the shipped beam's 6 modes: tools/config/beam-paper.toml, as in
# tests/controller).
set(PLANT_MODELS ${CMAKE_CURRENT_BINARY_DIR})
add_test(NAME plant.model COMMAND $<TARGET_FILE:beamgen> --out ${PLANT_MODELS}/model -q)
add_test(NAME plant.model_undamped COMMAND $<TARGET_FILE:beamgen> --out ${PLANT_MODELS}/model_undamped -q
         --set damping.rayleigh_alpha=0 --set damping.rayleigh_beta=0 --allow-unverified)
add_test(NAME plant.model_nofull COMMAND $<TARGET_FILE:beamgen> --out ${PLANT_MODELS}/model_nofull -q
         --set model.full_matrices_max_dof=10)
add_test(NAME plant.model_sparse COMMAND $<TARGET_FILE:beamgen> --out ${PLANT_MODELS}/model_sparse -q
         --set model.eigensolver=sparse)
add_test(NAME plant.model_siso COMMAND $<TARGET_FILE:beamgen> --out ${PLANT_MODELS}/model_siso -q
         --config ${PROJECT_SOURCE_DIR}/tools/config/beam-paper.toml --set control.structure=siso --allow-unverified)
# the loader's refusals are written against the paper's model (3 modes, tau 1 ms, N 10), with and
# without full matrices, in paper/
add_test(NAME plant.model_paper COMMAND $<TARGET_FILE:beamgen> --out ${PLANT_MODELS}/paper/model -q
         --config ${PROJECT_SOURCE_DIR}/tools/config/beam-paper.toml --allow-unverified)
add_test(NAME plant.model_paper_nofull COMMAND $<TARGET_FILE:beamgen> --out ${PLANT_MODELS}/paper/model_nofull -q
         --config ${PROJECT_SOURCE_DIR}/tools/config/beam-paper.toml --allow-unverified
         --set model.full_matrices_max_dof=10)
set_tests_properties(plant.model plant.model_undamped plant.model_nofull plant.model_sparse plant.model_siso
                     plant.model_paper plant.model_paper_nofull PROPERTIES FIXTURES_SETUP plant_model)

function(plant_test name)
  add_executable(test_plant_${name} test_plant_${name}.c)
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
# Bad command lines, option values and model files, each with its exit status and message.
add_test(NAME plant.cli COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_cli.sh $<TARGET_FILE:beamsim> ${PLANT_MODELS})
set_tests_properties(plant.regression plant.cli PROPERTIES FIXTURES_REQUIRED plant_model)

# The bus protocol against a scripted controller (private udpm port per test): the latch, the
# echo, late commands, the watchdog and --cmd-delay (scenarios: fake_ctl.c).
add_executable(plant_fake_ctl fake_ctl.c)
target_link_libraries(plant_fake_ctl PRIVATE plant_sim smartbeam_lcmtypes smartbeam_transport m)
foreach(scen IN ITEMS lockstep delay sample openloop gone realtime_early)
  add_test(NAME plant.bus_${scen}
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/run_bus_test.sh $<TARGET_FILE:beamsim>
                   $<TARGET_FILE:plant_fake_ctl> ${PLANT_MODELS}/model/model.json ${scen} udpm)
  set_tests_properties(plant.bus_${scen} PROPERTIES FIXTURES_REQUIRED plant_model TIMEOUT 120)
endforeach()
# the same protocol through shared memory (shm://NAME); the prompt realtime answer (Delta of
# slack) only there: udpm's round trip is about Delta (SPEC.md section 8)
foreach(scen IN ITEMS lockstep sample realtime realtime_sample realtime_early)
  add_test(NAME plant.bus_${scen}_shm
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/run_bus_test.sh $<TARGET_FILE:beamsim>
                   $<TARGET_FILE:plant_fake_ctl> ${PLANT_MODELS}/model/model.json ${scen} shm)
  set_tests_properties(plant.bus_${scen}_shm PROPERTIES FIXTURES_REQUIRED plant_model TIMEOUT 120)
endforeach()
# the realtime scenarios measure wall-clock pacing and latency: keep them alone on the machine
set_tests_properties(plant.bus_realtime_early plant.bus_realtime_shm plant.bus_realtime_sample_shm
                     plant.bus_realtime_early_shm PROPERTIES RUN_SERIAL TRUE)

# Process behaviour: no controller (exit 3 after --start-timeout), SIGTERM / SIGINT (exit 0).
add_test(NAME plant.process
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_process.sh $<TARGET_FILE:beamsim> ${PLANT_MODELS}/model/model.json)
set_tests_properties(plant.process PROPERTIES FIXTURES_REQUIRED plant_model TIMEOUT 120)

# Closed loop with the real controller, when it is part of the build.
if(TARGET beamctl)
  foreach(tp IN ITEMS udpm shm)
    add_test(NAME plant.closed_loop_beamctl_${tp}
             COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/run_closed_loop.sh $<TARGET_FILE:beamsim> $<TARGET_FILE:beamctl>
                     $<TARGET_FILE:plant_fake_ctl> ${PLANT_MODELS}/model ${tp})
    set_tests_properties(plant.closed_loop_beamctl_${tp} PROPERTIES FIXTURES_REQUIRED plant_model TIMEOUT 120)
  endforeach()
endif()
