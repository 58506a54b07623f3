# beamsim, the process (plant/beamsim/): its command line, its bus protocol against a scripted
# controller, its signals, and the closed loop with the real beamctl.

# Bad command lines, option values and model files, each with its exit status and message.
add_test(NAME plant.cli COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_cli.sh $<TARGET_FILE:beamsim> ${PLANT_MODELS})
set_tests_properties(plant.cli PROPERTIES FIXTURES_REQUIRED plant_model)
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

# The command channel's state machine in process (plant/beamsim/beamsim_latch.h), table-driven: a
# row per rule of the plant in README.md's failure table and of the timing contract, for
# latch_periods 0 and 1.
add_executable(test_plant_latch ${CMAKE_CURRENT_SOURCE_DIR}/test_plant_latch.c)
target_link_libraries(test_plant_latch PRIVATE beamsim_latch PkgConfig::CMOCKA m)
add_test(NAME plant.latch COMMAND test_plant_latch)
