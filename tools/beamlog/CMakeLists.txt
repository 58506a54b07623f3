# the conversion (beamlog_conv.h), beamlog's and its fuzz harness's
add_library(beamlog_conv STATIC beamlog_conv.c)
target_include_directories(beamlog_conv PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(beamlog_conv PUBLIC smartbeam_lcmtypes PkgConfig::LCM)
add_executable(beamlog beamlog.c)
target_link_libraries(beamlog PRIVATE beamlog_conv)
install(TARGETS beamlog RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

# beamrec: any transport URL (shm:// included, which lcm-logger cannot reach) into an LCM log file.
add_executable(beamrec beamrec.c)
target_link_libraries(beamrec PRIVATE smartbeam_transport PkgConfig::LCM)
install(TARGETS beamrec RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
