# Layer "runtime", the bottom: what every part shares and nothing else sees below it.
# The runtime the controller and the plant share (lcmtypes/runtime/): reading a file whole with its
# checks (sb_file), the typed JSON readers of model.json and gains.json (sb_json), the canonical
# text of a table and its SHA-256 (sb_canon), the dense Cholesky of the loaders (sb_linalg).
# The schema of gains.json shared by beamgen, the law's checks and the loaders (header only).
add_library(smartbeam_schema INTERFACE)
target_include_directories(smartbeam_schema INTERFACE $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}>
                                                     $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/smartbeam>)
# sb_canon alone (libcrypto, no JSON) is also beamgen's: the generator and both loaders hash the
# same text by the same code, in the order of sb_schema.h.
add_library(smartbeam_canon STATIC sb_canon.c)
target_include_directories(smartbeam_canon PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}>
                                                   $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/smartbeam>)
target_link_libraries(smartbeam_canon PRIVATE OpenSSL::Crypto)
add_library(smartbeam_runtime STATIC sb_file.c sb_json.c sb_linalg.c sb_cli.c)
target_include_directories(smartbeam_runtime PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}>
                                                     $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/smartbeam>)
target_link_libraries(smartbeam_runtime PUBLIC smartbeam_canon PkgConfig::JANSSON)
# Clocks, sleeps, signals and the real-time set-up (SCHED_FIFO, mlockall, thread stacks) of both
# processes (sb_rt): no file format, no JSON.
add_library(smartbeam_rt STATIC sb_rt.c)
target_include_directories(smartbeam_rt PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}>
                                                $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/smartbeam>)
target_link_libraries(smartbeam_rt PRIVATE Threads::Threads)

