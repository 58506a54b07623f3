add_subdirectory(beamgen)
install(FILES config/beam.toml DESTINATION ${CMAKE_INSTALL_DATADIR}/smartbeam)
