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

# systemd's Type=notify (READY=1, the watchdog pings, STATUS=): libsystemd's sd_notify, sent from
# a thread of its own, never from the control loop (ctl_notify.h). Optional: without libsystemd
# (libsystemd-dev, tools/install_deps.sh) beamctl builds and runs, and says at start, when systemd
# started it, that it cannot notify.
pkg_check_modules(LIBSYSTEMD QUIET IMPORTED_TARGET libsystemd)
add_library(controller_notify STATIC ctl_notify.c)
target_include_directories(controller_notify PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(controller_notify PRIVATE smartbeam_rt Threads::Threads)
if(LIBSYSTEMD_FOUND)
  target_compile_definitions(controller_notify PRIVATE SMARTBEAM_HAVE_SYSTEMD SMARTBEAM_SYSTEMD_VERSION=${LIBSYSTEMD_VERSION})
  target_link_libraries(controller_notify PRIVATE PkgConfig::LIBSYSTEMD)
else()
  message(WARNING "libsystemd not found: beamctl's sd_notify (READY=1, the watchdog) is a no-op, and its unit "
                  "(Type=notify) cannot start; install libsystemd-dev (tools/install_deps.sh)")
endif()

# The service: control loop + I/O thread over LCM.
add_executable(beamctl beamctl.c ctl_io.c)
target_link_libraries(beamctl PRIVATE controller_seq controller_law controller_gains_load smartbeam_lcmtypes smartbeam_transport
                      smartbeam_rt controller_notify Threads::Threads m)
smartbeam_program(beamctl "MROF-DSMC controller of the smart beam (real-time loop over LCM or shm)")
# The example unit, with ExecStart pointing at the installed beamctl (tests/controller: systemd-analyze
# verify and the watchdog test).
configure_file(beamctl.service.in ${CMAKE_CURRENT_BINARY_DIR}/beamctl.service @ONLY)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/beamctl.service smartbeam.sysusers
        DESTINATION ${CMAKE_INSTALL_DATADIR}/smartbeam/systemd)
