# The transport (layer "transport": sees the runtime only): one interface for LCM URLs and
# shm://NAME (sb_transport.h), the shared-memory segment (sb_shm), the route check (sb_route), the
# lock-free ring and the I/O-thread skeleton both processes build on (sb_ring.h, sb_io).
find_package(Threads REQUIRED)
# The transport interface of the plant and the controller: LCM providers, or shm://NAME.
add_library(smartbeam_transport STATIC sb_transport.c sb_shm.c sb_route.c)
target_include_directories(smartbeam_transport PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}>
                                                      $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/smartbeam>)
target_link_libraries(smartbeam_transport PUBLIC PkgConfig::LCM PRIVATE rt)

# The skeleton of both processes' I/O threads (sb_io.h): the thread, its two rings, the loop's
# wait with a deadline, the transports' health. Inside the build only (beamctl's ctl_io, beamsim's
# beamsim_io).
add_library(smartbeam_io STATIC sb_io.c)
target_include_directories(smartbeam_io PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(smartbeam_io PUBLIC smartbeam_transport PRIVATE smartbeam_rt Threads::Threads)

