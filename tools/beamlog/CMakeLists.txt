add_executable(beamlog beamlog.c)
target_link_libraries(beamlog PRIVATE smartbeam_lcmtypes PkgConfig::LCM)
smartbeam_program(beamlog "smartbeam LCM log to CSV per channel and summary.json")

# beamrec: any transport URL (shm:// included, which lcm-logger cannot reach) into an LCM log file.
add_executable(beamrec beamrec.c)
target_link_libraries(beamrec PRIVATE smartbeam_transport PkgConfig::LCM)
smartbeam_program(beamrec "record smartbeam channels of any transport (shm:// included) to an LCM log")
