add_subdirectory(beamgen)
