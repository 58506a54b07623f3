# The MROF-DSMC law (real-time, no I/O) and the gain-table loader (runs once, before the loop).
# Layer "law": sees the runtime only, never the bus (controller/README.md).

# The law links nothing but libm, so it can go wherever the loop runs.
add_library(controller_law STATIC mrof_gains.c mrof_law.c)
target_include_directories(controller_law PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}>
                                                 $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/smartbeam>)
target_link_libraries(controller_law PUBLIC m PRIVATE smartbeam_schema)

add_library(controller_gains_load STATIC mrof_gains_load.c)
target_link_libraries(controller_gains_load PUBLIC controller_law PRIVATE smartbeam_runtime)

# Exported as smartbeam::law and smartbeam::gains (find_package(smartbeam)): the law and its table
# loader for a controller of one's own; libsmartbeam_law.a, libsmartbeam_gains.a.
set_target_properties(controller_law PROPERTIES EXPORT_NAME law OUTPUT_NAME smartbeam_law)
set_target_properties(controller_gains_load PROPERTIES EXPORT_NAME gains OUTPUT_NAME smartbeam_gains)
add_library(smartbeam::law ALIAS controller_law)
add_library(smartbeam::gains ALIAS controller_gains_load)
install(TARGETS controller_law controller_gains_load EXPORT smartbeamTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(FILES mrof_law.h mrof_gains.h mrof_gains_load.h DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/smartbeam)

# Timing of one step on a real table: bench_step GAINS.JSON [CALLS]. Not a test (figures depend
# on the machine); run it by hand on the target.
add_executable(controller_bench_step bench_step.c)
set_target_properties(controller_bench_step PROPERTIES OUTPUT_NAME bench_step)
target_link_libraries(controller_bench_step PRIVATE controller_law controller_gains_load)
smartbeam_bin(controller_bench_step)
