# Controller: the MROF-DSMC law (real-time, no I/O) and the gain-table loader (runs once, before
# the loop). See README.md in this folder.

# The law links nothing but libm, so it can go wherever the loop runs.
add_library(controller_law STATIC mrof_gains.c mrof_law.c)
target_include_directories(controller_law PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(controller_law PUBLIC m)

# Reading a configuration file whole, refusing FIFOs, devices, directories and oversized files
# (shared with the plant's model loader).
add_library(smartbeam_file STATIC sb_file.c)
target_include_directories(smartbeam_file PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})

add_library(controller_gains_load STATIC mrof_gains_load.c)
target_link_libraries(controller_gains_load PUBLIC controller_law PRIVATE smartbeam_file PkgConfig::JANSSON
                      OpenSSL::Crypto)

# Timing of one step on a real table: bench_step GAINS.JSON [CALLS]. Not a test (figures depend
# on the machine); run it by hand on the target.
add_executable(controller_bench_step bench_step.c)
set_target_properties(controller_bench_step PROPERTIES OUTPUT_NAME bench_step)
target_link_libraries(controller_bench_step PRIVATE controller_law controller_gains_load)

# Real-time set-up helpers (SCHED_FIFO, mlockall, thread stacks, clocks), shared with beamsim.
add_library(smartbeam_rt STATIC rt_util.c)
target_include_directories(smartbeam_rt PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(smartbeam_rt PRIVATE Threads::Threads)

# Which sensor messages the controller believes (sequence and age of the data): pure decisions,
# tested alone (tests/controller/test_controller_seq.c).
add_library(controller_seq STATIC ctl_seq.c)
target_include_directories(controller_seq PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})

# beamctl's supervisor: the state machine around the law (waiting, running, fault, restart, the
# lockstep and realtime clocks' timeouts), pure, tested alone (tests/controller/test_controller_supervisor.c).
add_library(controller_supervisor STATIC ctl_supervisor.c)
target_include_directories(controller_supervisor PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(controller_supervisor PUBLIC controller_law controller_seq smartbeam_lcmtypes)

# The service: control loop + I/O thread over LCM.
add_executable(beamctl beamctl.c ctl_io.c)
target_link_libraries(beamctl PRIVATE controller_supervisor controller_seq controller_law controller_gains_load smartbeam_lcmtypes smartbeam_transport
                      smartbeam_rt Threads::Threads m)
install(TARGETS beamctl RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(FILES beamctl.service smartbeam.sysusers DESTINATION ${CMAKE_INSTALL_DATADIR}/smartbeam/systemd)
