# the conversion (beamlog_conv.h), beamlog's and its fuzz harness's
add_library(beamlog_conv STATIC beamlog_conv.c)
target_include_directories(beamlog_conv PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(beamlog_conv PUBLIC smartbeam_lcmtypes PkgConfig::LCM)
add_executable(beamlog beamlog.c)
target_link_libraries(beamlog PRIVATE beamlog_conv)
install(TARGETS beamlog RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

# The reading half of beamrec and beambridge (tap.h): channels of a transport URL to a sink.
add_library(beamtap STATIC tap.c)
target_link_libraries(beamtap PUBLIC smartbeam_transport)
# beamrec: any transport URL (shm:// included, which lcm-logger cannot reach) into an LCM log file.
add_executable(beamrec beamrec.c)
target_link_libraries(beamrec PRIVATE beamtap PkgConfig::LCM)
# beambridge: a shm:// segment's channels mirrored to an LCM URL (lcm-logger, lcm-spy).
add_executable(beambridge beambridge.c)
target_link_libraries(beambridge PRIVATE beamtap)
install(TARGETS beamrec beambridge RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
