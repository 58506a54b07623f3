add_executable(beamlog beamlog.c)
target_link_libraries(beamlog PRIVATE smartbeam_lcmtypes PkgConfig::LCM)
install(TARGETS beamlog RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
