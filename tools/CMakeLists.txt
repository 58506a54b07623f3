add_subdirectory(beamgen)
add_subdirectory(beamlog)
install(FILES config/beam.toml DESTINATION ${CMAKE_INSTALL_DATADIR}/smartbeam)
add_subdirectory(python)
