add_executable(beamlog beamlog.c)
target_link_libraries(beamlog PRIVATE smartbeam_lcmtypes PkgConfig::LCM)
install(TARGETS beamlog RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

# beamrec: any transport URL (shm:// included, which lcm-logger cannot reach) into an LCM log file.
add_executable(beamrec beamrec.c)
target_link_libraries(beamrec PRIVATE smartbeam_transport PkgConfig::LCM)
install(TARGETS beamrec RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
