# beamsim, the process (plant/beamsim/): its command line, its bus protocol against a scripted
# controller, its signals, and the closed loop with the real beamctl.

# Bad command lines, option values and model files, each with its exit status and message.
add_test(NAME plant.cli COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_cli.sh $<TARGET_FILE:beamsim> ${PLANT_MODELS})
set_tests_properties(plant.cli PROPERTIES FIXTURES_REQUIRED plant_model)
# The bus protocol against a scripted controller (private udpm port per test): the latch, the
# echo, late commands, the watchdog, --cmd-delay and another timing contract's commands (scenarios:
# fake_ctl.c), under either contract: plant.bus_SCEN on a model latched at the boundary that follows
# its data (latch_periods 0, model_latch0), plant.bus_SCEN_l1 on the shipped one (1) where the
# protocol differs (lockstep waits and re-publications, per-sample's first command, the start's
# u(1), late commands, SHUTDOWN, the realtime slack).
add_executable(plant_fake_ctl fake_ctl.c)
target_link_libraries(plant_fake_ctl PRIVATE plant_sim smartbeam_lcmtypes smartbeam_transport m)
function(plant_bus_test name scen model tp)
  add_test(NAME plant.${name}
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/run_bus_test.sh $<TARGET_FILE:beamsim>
                   $<TARGET_FILE:plant_fake_ctl> ${PLANT_MODELS}/${model}/model.json ${scen} ${tp})
  set_tests_properties(plant.${name} PROPERTIES FIXTURES_REQUIRED plant_model TIMEOUT 120)
endfunction()
foreach(scen IN ITEMS lockstep delay sample openloop gone contract)
  plant_bus_test(bus_${scen} ${scen} model_latch0 udpm)
endforeach()
foreach(scen IN ITEMS lockstep delay sample gone contract)
  plant_bus_test(bus_${scen}_l1 ${scen} model udpm)
endforeach()
# a command sent a period ahead of its latch (the latch_periods 1 contract): udpm's round trip
# meets its tau of slack
plant_bus_test(bus_realtime_early realtime_early model udpm)
# the same protocol through shared memory (shm://NAME); the prompt realtime answer of
# latch_periods 0 (Delta of slack) only there: udpm's round trip is about Delta (SPEC.md section 8)
foreach(scen IN ITEMS lockstep sample realtime realtime_sample)
  plant_bus_test(bus_${scen}_shm ${scen} model_latch0 shm)
endforeach()
foreach(scen IN ITEMS lockstep sample realtime_sample)
  plant_bus_test(bus_${scen}_l1_shm ${scen} model shm)
endforeach()
plant_bus_test(bus_realtime_early_shm realtime_early model shm)
# the realtime scenarios measure wall-clock pacing and latency: keep them alone on the machine
set_tests_properties(plant.bus_realtime_early plant.bus_realtime_shm plant.bus_realtime_sample_shm
                     plant.bus_realtime_sample_l1_shm plant.bus_realtime_early_shm PROPERTIES RUN_SERIAL TRUE)

# Process behaviour: no controller (exit 3 after --start-timeout; the start handshake under both
# timing contracts), SIGTERM / SIGINT (exit 0).
add_test(NAME plant.process
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_process.sh $<TARGET_FILE:beamsim> ${PLANT_MODELS}/model/model.json
                 ${PLANT_MODELS}/model_latch0/model.json)
set_tests_properties(plant.process PROPERTIES FIXTURES_REQUIRED plant_model TIMEOUT 120)

# Closed loop with the real controller, when it is part of the build: the table and model latched at
# the boundary after the data (model_latch0), and the shipped ones, latched a period later (_l1).
if(TARGET beamctl)
  foreach(tp IN ITEMS udpm shm)
    foreach(variant IN ITEMS "" _l1)
      set(_dir model_latch0)
      if(variant STREQUAL "_l1")
        set(_dir model)
      endif()
      add_test(NAME plant.closed_loop_beamctl_${tp}${variant}
               COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/run_closed_loop.sh $<TARGET_FILE:beamsim> $<TARGET_FILE:beamctl>
                       $<TARGET_FILE:plant_fake_ctl> ${PLANT_MODELS}/${_dir} ${tp})
      set_tests_properties(plant.closed_loop_beamctl_${tp}${variant} PROPERTIES FIXTURES_REQUIRED plant_model
                           TIMEOUT 120)
    endforeach()
  endforeach()
endif()

# The command channel's state machine in process (plant/beamsim/beamsim_latch.h), table-driven: a
# row per rule of the plant in README.md's failure table and of the timing contract, for
# latch_periods 0 and 1.
add_executable(test_plant_latch ${CMAKE_CURRENT_SOURCE_DIR}/test_plant_latch.c)
target_link_libraries(test_plant_latch PRIVATE beamsim_latch PkgConfig::CMOCKA m)
add_test(NAME plant.latch COMMAND test_plant_latch)
