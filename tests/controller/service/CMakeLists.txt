# The service (controller/service/): the supervisor, sequencing, notification, and beamctl as a
# process against a test peer.
# The step and the supervisor's period functions allocate nothing, under both timing contracts
# (the default table, latched one period later, and default_latch0): the allocator is wrapped at
# link time and counted.
controller_test(noalloc ${CTL_TABLES}/default/gains.json ${CTL_TABLES}/default_latch0/gains.json)
target_link_options(test_controller_noalloc PRIVATE
                    -Wl,--wrap=malloc -Wl,--wrap=calloc -Wl,--wrap=realloc -Wl,--wrap=free)
target_link_libraries(test_controller_noalloc PRIVATE controller_supervisor)
set_tests_properties(controller.noalloc PROPERTIES FIXTURES_REQUIRED controller_tables)

# The beamctl process against a lockstep test peer over LCM (private udpm port per run):
# commands bit-identical to an in-process law fed the plant's echo, fault and recovery, per-sample
# input with a duplicated and a missing sample and a period of two echoes, a plant that holds the
# previous command or clamps (echo), the realtime clock computing on data arrival with the slack,
# garbage and bad echoes on the sensor channel, and SIGTERM with the safe output last. Issue 13:
# forged periods (2^62, INT64_MAX, a lone jump, a lone old count) and a restarted count, forged
# start requests mid-run, forged and duplicated samples (identical, conflicting) and missed counted
# once, and beamctl stopped for 1 s over udpm (no command for a period the plant left behind).
# Issue 20: a source of the other timing contract refused (said once, counted, safe outputs, no
# command from the law), batched and per-sample.
# Each scenario under the shipped table's timing contract (latch_periods 1: u(0) and u(1) for a
# start request, each command for the period after next, predicted with the command sent ahead)
# and, as .latch0, under the same design latched at the boundary (beamgen --set
# control.latch_periods=0); over shm:// the scenarios whose path differs from udpm's (the direct
# path) under both.
add_executable(fake_plant fake_plant.c)
target_link_libraries(fake_plant PRIVATE controller_law controller_gains_load smartbeam_lcmtypes smartbeam_transport m)
smartbeam_bin(fake_plant) # run_bench.sh drives it too
# process_test(NAME SCENARIO TRANSPORT [LATCH])
function(process_test name scenario transport)
  add_test(NAME ${name}
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/run_process_test.sh $<TARGET_FILE:beamctl>
                   $<TARGET_FILE:fake_plant> $<TARGET_FILE:beamgen> ${scenario} ${transport} ${ARGN})
  set_tests_properties(${name} PROPERTIES TIMEOUT 120)
  # the timed scenarios (slack against Delta, late commands on purpose, the realtime clock): alone
  # on the machine, not beside the rest of the suite on 2 cores (their figures were off under that
  # load)
  if(scenario MATCHES "^(echo|realtime|sample|backlog)$")
    set_tests_properties(${name} PROPERTIES RUN_SERIAL TRUE)
  endif()
  # the hostile-input scenarios of issue 13 belong to the fault group too: ctest -L faults
  if(scenario MATCHES "^(forge_period|forge_start|sample_forge|backlog)$")
    set_tests_properties(${name} PROPERTIES LABELS faults)
  endif()
endfunction()
set(CTL_SCENARIOS basic fault sample echo realtime garbage forge_period forge_start sample_forge backlog contract
    sample_contract)
foreach(scenario IN LISTS CTL_SCENARIOS)
  process_test(controller.process.${scenario} ${scenario} udpm)
  process_test(controller.process.${scenario}.latch0 ${scenario} udpm 0)
  # the same over the shared-memory transport (realtime: over udpm only)
  if(NOT scenario STREQUAL "realtime")
    process_test(controller.process.${scenario}.shm ${scenario} shm)
  endif()
endforeach()
foreach(scenario IN ITEMS basic garbage contract)
  process_test(controller.process.${scenario}.shm.latch0 ${scenario} shm 0)
endforeach()
# The deployment policy: a table that failed its verification (the paper's design) or has none (an
# older beamgen) is refused, naming the file, the worst case and its radius; --allow-unverified
# runs it with a warning.
add_test(NAME controller.process.unverified
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/run_unverified_test.sh $<TARGET_FILE:beamctl> $<TARGET_FILE:beamgen>
                 ${PROJECT_SOURCE_DIR}/tools/config/beam-paper.toml)
set_tests_properties(controller.process.unverified PROPERTIES TIMEOUT 120)

# Which sensor indices the controller believes (controller/service/ctl_seq.h): forged, jumped and
# restarted counts, silences, and the age of a period's data on the realtime clock (issue 13).
controller_test(seq)
target_link_libraries(test_controller_seq PRIVATE controller_seq)

# beamctl's supervisor (controller/service/ctl_supervisor.h) in-process: every transition of the failure
# table it decides (start, sequence, repeat, stale, gap, new count, timeout, FAULT, recovery,
# rejection, echo, deadline, backlog, the realtime clock, shutdown), against the law called directly.
controller_test(supervisor)
target_link_libraries(test_controller_supervisor PRIVATE controller_supervisor)

# The service (issue 16): ctl_notify alone (a loop that stops counting while the notify thread
# lives: no pings); beamctl with this test as systemd (its own NOTIFY_SOCKET, WATCHDOG_USEC 200 ms)
# against the realtime beamsim: READY=1, the WATCHDOG=1 rhythm, no pings while the data or the
# loop is stopped or the plant gone, STOPPING=1 (skipped without libsystemd); the unit file
# (systemd-analyze verify, the sysusers entry); both loops at SCHED_FIFO with memory locked, as the
# unit runs beamctl (skipped, 77, where SCHED_FIFO or mlockall is refused).
controller_test(notify)
target_link_libraries(test_controller_notify PRIVATE controller_notify Threads::Threads)
add_test(NAME controller.service.unit
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_unit.sh ${PROJECT_BINARY_DIR}/controller/service/beamctl.service
                 ${PROJECT_SOURCE_DIR}/controller/service/smartbeam.sysusers $<TARGET_FILE:beamctl> ${CMAKE_INSTALL_FULL_BINDIR})
set_tests_properties(controller.service.unit PROPERTIES TIMEOUT 60 SKIP_RETURN_CODE 77)
if(TARGET beamsim)
  add_test(NAME controller.service.watchdog
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test_watchdog.py $<TARGET_FILE:beamctl>
                   $<TARGET_FILE:beamsim> $<TARGET_FILE:beamgen>)
  add_test(NAME controller.process.rt
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_rt.sh $<TARGET_FILE:beamctl> $<TARGET_FILE:beamsim>
                   $<TARGET_FILE:beamgen>)
  # the watchdog's rhythm is timed, and the SCHED_FIFO pair would preempt the rest: alone
  set_tests_properties(controller.service.watchdog PROPERTIES TIMEOUT 90 SKIP_RETURN_CODE 77 RUN_SERIAL TRUE)
  set_tests_properties(controller.process.rt PROPERTIES TIMEOUT 60 SKIP_RETURN_CODE 77 RUN_SERIAL TRUE)
endif()
