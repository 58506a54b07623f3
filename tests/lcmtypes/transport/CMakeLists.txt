# The transport (lcmtypes/transport/): LCM URLs and shm:// round trips, losses, refusals, hostile
# segments; the I/O-thread skeleton; the ping-pong floors of the benchmarks.
add_executable(test_transport test_transport.c)
target_link_libraries(test_transport PRIVATE smartbeam_transport PkgConfig::CMOCKA)
add_test(NAME wire.transport COMMAND test_transport)
set_tests_properties(wire.transport PROPERTIES TIMEOUT 120)
# the cases that need privileges, alone: skipped (77) with the reason where refused (a container, a
# chroot, a user without the capability)
foreach(case IN ITEMS other_owner device_at_path full_tmpfs)
  add_test(NAME wire.transport.${case} COMMAND test_transport test_${case})
  set_tests_properties(wire.transport.${case} PROPERTIES TIMEOUT 60 SKIP_RETURN_CODE 77)
endforeach()

# The I/O-thread skeleton both processes share (sb_io.h): the loop's wait (deadline, tokens, a
# token with nothing behind it, the stop flag, the direct path), the thread, the outbox, the health.
add_executable(test_io test_io.c)
target_link_libraries(test_io PRIVATE smartbeam_io smartbeam_rt Threads::Threads PkgConfig::CMOCKA)
add_test(NAME wire.io COMMAND test_io)
set_tests_properties(wire.io PROPERTIES TIMEOUT 60)


# the floor under the round trip (tools/run_bench.sh): a bare futex ping-pong between two processes,
# the same spinning, and sb_transport's shm:// alone
add_executable(bench_ipc bench_ipc.c)
target_link_libraries(bench_ipc PRIVATE smartbeam_transport)
smartbeam_bin(bench_ipc)
