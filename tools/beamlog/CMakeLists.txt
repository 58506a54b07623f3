# the conversion (beamlog_conv.h), beamlog's and its fuzz harness's
add_library(beamlog_conv STATIC beamlog_conv.c)
target_include_directories(beamlog_conv PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(beamlog_conv PUBLIC smartbeam_lcmtypes PkgConfig::LCM)
add_executable(beamlog beamlog.c)
target_link_libraries(beamlog PRIVATE beamlog_conv)
smartbeam_program(beamlog "smartbeam LCM log to CSV per channel and summary.json")

# The reading half of beamrec and beambridge (tap.h): channels of a transport URL to a sink.
add_library(beamlog_tap STATIC tap.c)
target_link_libraries(beamlog_tap PUBLIC smartbeam_transport smartbeam_rt PRIVATE smartbeam_version)
# beamrec: any transport URL (shm:// included, which lcm-logger cannot reach) into an LCM log file.
add_executable(beamrec beamrec.c)
target_link_libraries(beamrec PRIVATE beamlog_tap PkgConfig::LCM)
# beambridge: a shm:// segment's channels mirrored to an LCM URL (lcm-logger, lcm-spy).
add_executable(beambridge beambridge.c)
target_link_libraries(beambridge PRIVATE beamlog_tap)
smartbeam_program(beamrec "record smartbeam channels of any transport (shm:// included) to an LCM log")
smartbeam_program(beambridge "mirror the channels of a smartbeam shm:// segment to an LCM URL")
