# Faults, load and leaks with the real programs (issue 7). Each script starts and stops every
# process it needs, on a private udpm port or shm segment, and cleans up whatever happens.
set(_progs $<TARGET_FILE:beamgen> $<TARGET_FILE:beamctl> $<TARGET_FILE:beamsim> $<TARGET_FILE:beamlog>)

# The scenarios that run the loop do so on a table and model latched at the boundary that follows
# their data (latch_periods 0, the protocol they were written for: faults.NAME) and on ones latched a
# period later (latch_periods 1, the shipped default: faults.NAME_l1), the last argument.

# kill -9 of the plant, of the controller, of both over shm; SIGTERM of both (realtime, 1 kHz);
# kill -9 of the realtime plant under a lockstep controller (plant_lockstep)
foreach(scenario IN ITEMS plant ctl shm plant_lockstep)
  foreach(latch IN ITEMS 0 1)
    set(_name faults.kill.${scenario})
    if(latch EQUAL 1)
      set(_name ${_name}_l1)
    endif()
    add_test(NAME ${_name} COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_kill.sh ${_progs} ${scenario} ${latch})
    # realtime runs with log-time checks: alone, not beside the rest of the suite on 2 cores
    set_tests_properties(${_name} PROPERTIES TIMEOUT 120 RUN_SERIAL TRUE)
  endforeach()
endforeach()

# valgrind memcheck of beamgen, beamctl (udpm and shm), beamsim and beamlog on short closed loops.
# Not in the sanitizer build: valgrind cannot run ASan binaries (the ASan build checks the same
# runs its own way).
if(NOT SMARTBEAM_SANITIZE)
  add_test(NAME faults.valgrind COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_valgrind.sh ${_progs})
  set_tests_properties(faults.valgrind PROPERTIES TIMEOUT 600)
endif()

# refusals: URLs, channels, limits, hostile gain tables and models (nothing published); clamping
# by the controller and by the plant
add_test(NAME faults.refusals COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_refusals.sh ${_progs})
set_tests_properties(faults.refusals PROPERTIES TIMEOUT 180)

# signals: every catchable terminating signal sent to a running beamctl ends it with the safe
# output (SHUTDOWN) as its last command; SIGPIPE is ignored by both; beamsim survives a stderr on a
# closed pipe (issue 13, item 14)
add_test(NAME faults.signals COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_signals.sh ${_progs})
set_tests_properties(faults.signals PROPERTIES TIMEOUT 180)

# the lockstep loop loses no period while stress-ng loads both cores (the 10-minute realtime
# version: tools/run_load.sh)
add_test(NAME faults.load_lockstep COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_load_lockstep.sh ${_progs} 0)
add_test(NAME faults.load_lockstep_l1 COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_load_lockstep.sh ${_progs} 1)
# alone: its stress-ng would disturb every other test
set_tests_properties(faults.load_lockstep faults.load_lockstep_l1 PROPERTIES TIMEOUT 180 RUN_SERIAL TRUE)

# hostile shared memory (issue 13): the segment truncated, removed, its header, table or ring words
# overwritten while the pair runs; a FIFO, symlink, device or empty file at its path; creation
# with too little room. The mid-run scenarios run the realtime pair: alone.
# device and full_tmpfs need privileges (CAP_MKNOD; a private mount): skipped (77) with the reason
# where they are missing (a container, a chroot).
function(faults_shm_hostile name scenario latch)
  add_test(NAME faults.shm_hostile.${name}
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_shm_hostile.sh $<TARGET_FILE:beamgen> $<TARGET_FILE:beamctl>
                   $<TARGET_FILE:beamsim> ${scenario} ${latch})
  set_tests_properties(faults.shm_hostile.${name} PROPERTIES TIMEOUT 90 SKIP_RETURN_CODE 77)
endfunction()
foreach(scenario IN ITEMS truncate unlink header claiming rings fifo symlink device empty full full_tmpfs)
  faults_shm_hostile(${scenario} ${scenario} 0)
endforeach()
# the faults under a running pair, latched a period later
foreach(scenario IN ITEMS truncate unlink header claiming rings)
  faults_shm_hostile(${scenario}_l1 ${scenario} 1)
  set_tests_properties(faults.shm_hostile.${scenario} faults.shm_hostile.${scenario}_l1 PROPERTIES RUN_SERIAL TRUE)
endforeach()

# What the plant takes from its command channel (issue 13): one controller per channel (two
# beamctl, the second refused; it takes over after the first's SHUTDOWN), forged and spoofed
# SHUTDOWN commands with 150 V beside beamctl, beamctl --safe-volts 120 stopped by SIGTERM
# (lockstep and realtime), beamctl stopped 1 s beside a realtime plant (its backlog answered),
# a forged controller answering from data 50 periods old. forge_cmd publishes the forgeries.
add_executable(faults_forge_cmd forge_cmd.c)
target_link_libraries(faults_forge_cmd PRIVATE smartbeam_lcmtypes smartbeam_transport)
foreach(scenario IN ITEMS two_ctl shutdown spoof safe_volts safe_volts_rt stop_ctl stale)
  foreach(latch IN ITEMS 0 1)
    set(_name faults.cmd_source.${scenario})
    if(latch EQUAL 1)
      set(_name ${_name}_l1)
    endif()
    add_test(NAME ${_name}
             COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_cmd_source.sh ${_progs} $<TARGET_FILE:faults_forge_cmd>
                     ${scenario} ${latch})
    set_tests_properties(${_name} PROPERTIES TIMEOUT 120)
    # realtime runs checked period by period: alone, not beside the rest of the suite on 2 cores
    if(scenario MATCHES "^(two_ctl|safe_volts_rt|stop_ctl)$")
      set_tests_properties(${_name} PROPERTIES RUN_SERIAL TRUE)
    endif()
  endforeach()
endforeach()

# every test of this folder is in the fault group (ctest -L faults), with the hostile-input tests
# of other folders that carry the label (controller.process.forge_*, beamgen.outputs, wire.route)
get_property(_fault_tests DIRECTORY PROPERTY TESTS)
set_tests_properties(${_fault_tests} PROPERTIES LABELS faults)
