# beamctl, the controller service: its I/O thread, the supervisor around the law, systemd
# notification and the program. Layer "controller" (controller/README.md).

# Which sensor messages the controller believes (sequence and age of the data): pure decisions,
# tested alone (tests/controller/service/test_controller_seq.c).
add_library(controller_seq STATIC ctl_seq.c)
target_include_directories(controller_seq PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})

# beamctl's supervisor: the state machine around the law (waiting, running, fault, restart, the
# lockstep and realtime clocks' timeouts), pure, tested alone (tests/controller/service/test_controller_supervisor.c).
add_library(controller_supervisor STATIC ctl_supervisor.c)
target_include_directories(controller_supervisor PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(controller_supervisor PUBLIC controller_law controller_seq smartbeam_lcmtypes)

# beamctl's I/O thread and its rings (ctl_io.h), with its decoders (ctl_decode.h: also a detached
# instance, fed message by message, for the tests and the fuzz harnesses).
add_library(controller_io STATIC ctl_io.c)
target_include_directories(controller_io PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(controller_io PUBLIC controller_seq controller_law smartbeam_lcmtypes smartbeam_transport smartbeam_io
                      smartbeam_wire smartbeam_rt Threads::Threads m)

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
add_executable(beamctl beamctl.c)
target_link_libraries(beamctl PRIVATE controller_io controller_supervisor controller_seq controller_law controller_gains_load
                      controller_notify smartbeam_lcmtypes smartbeam_transport smartbeam_rt smartbeam_runtime Threads::Threads m)
smartbeam_program(beamctl "MROF-DSMC controller of the smart beam (real-time loop over LCM or shm)")
# The example unit, with ExecStart pointing at the installed beamctl (tests/controller: systemd-analyze
# verify and the watchdog test).
configure_file(beamctl.service.in ${CMAKE_CURRENT_BINARY_DIR}/beamctl.service @ONLY)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/beamctl.service smartbeam.sysusers
        DESTINATION ${CMAKE_INSTALL_DATADIR}/smartbeam/systemd)
