# The wire: logging with lcm-logger, replay with lcm-logplayer, determinism of lockstep runs.
find_program(LCM_LOGGER lcm-logger REQUIRED)
find_program(LCM_LOGPLAYER lcm-logplayer REQUIRED)
add_test(NAME wire.replay
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_replay.sh $<TARGET_FILE:beamctl> $<TARGET_FILE:fake_plant>
                 $<TARGET_FILE:beamgen> $<TARGET_FILE:beamlog>)
set_tests_properties(wire.replay PROPERTIES TIMEOUT 180)

add_test(NAME wire.netns
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_netns.sh $<TARGET_FILE:beamctl> $<TARGET_FILE:fake_plant>
                 $<TARGET_FILE:beamgen>)
set_tests_properties(wire.netns PROPERTIES TIMEOUT 120 SKIP_RETURN_CODE 77)

# beamlog's CSV columns, every message type, against an LCM log written by the test.
add_executable(test_beamlog test_beamlog.c)
target_link_libraries(test_beamlog PRIVATE smartbeam_lcmtypes PkgConfig::LCM PkgConfig::CMOCKA)
add_test(NAME wire.beamlog COMMAND test_beamlog $<TARGET_FILE:beamlog>)
# The threat model's ttl=0 route check (LCM issue 158): a warning naming the interface when the
# group is not routed to the loopback, none once it is pinned there (in a namespace of its own)
add_test(NAME wire.route
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_route.sh $<TARGET_FILE:beamctl> $<TARGET_FILE:beamsim>
                 $<TARGET_FILE:beamgen>)
set_tests_properties(wire.route PROPERTIES TIMEOUT 60 SKIP_RETURN_CODE 77 LABELS faults)
# The shm-to-LCM mirror (issue 16): a lockstep shm run through beambridge to a private udpm port,
# recorded by lcm-logger: the log's counts are the loop's own, and its sensors replayed with
# lcm-logplayer reproduce the commands bit for bit; the segment's removal, SIGTERM, bad options.
add_test(NAME wire.bridge
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_bridge.sh $<TARGET_FILE:beamgen> $<TARGET_FILE:beamctl>
                 $<TARGET_FILE:beamsim> $<TARGET_FILE:beamlog> $<TARGET_FILE:beambridge>)
set_tests_properties(wire.bridge PROPERTIES TIMEOUT 120)
# The delaying link between two hosts' udpm buses (a fixture for kernels without tc netem; also
# tools/run_one.sh --link-delay-us), in build/bin/ beside the programs it carries.
add_executable(delay_relay delay_relay.c)
target_link_libraries(delay_relay PRIVATE m)
smartbeam_bin(delay_relay)
# Two hosts: beamsim (realtime, full plant, ZOH) and beamctl (realtime) in two
# network namespaces, udpm across a link delayed 500 +- 200 us each way (tc netem, else delay_relay):
# >= 99 % latched, the slack and the link's latency printed, the acceptance at +-200 V. Skipped (77)
# with the reason where namespaces or veth cannot be made.
add_test(NAME wire.two_hosts
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_two_hosts.sh ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR})
set_tests_properties(wire.two_hosts PROPERTIES TIMEOUT 150 SKIP_RETURN_CODE 77 RUN_SERIAL TRUE)
# the folder's tests as a group: ctest -L wire
set_property(TEST wire.replay wire.netns wire.beamlog wire.route wire.bridge wire.two_hosts APPEND PROPERTY LABELS wire)
