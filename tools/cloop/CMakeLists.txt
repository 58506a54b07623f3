# The closed loop in one process (layer "loop": the law and the simulation library, no bus, no
# threads): cloop (the run) and beamloop (the program the study and the report's bound run).
add_library(cloop STATIC cloop.c)
target_include_directories(cloop PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(cloop PUBLIC controller_law plant_sim m)

add_executable(beamloop beamloop.c)
target_link_libraries(beamloop PRIVATE cloop controller_gains_load smartbeam_runtime)
smartbeam_program(beamloop "the closed loop of the smart beam in one process: law and plant linked, exact ZOH")
