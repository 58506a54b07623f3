# beamsim, the process that plays the beam on the bus (layer "plant": the simulation library, the
# wire, the transport and the runtime; never the controller's headers).
find_package(Threads REQUIRED)

# The I/O thread of beamsim (transport in and out, off the simulation loop).
add_library(beamsim_io STATIC beamsim_io.c)
target_include_directories(beamsim_io PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(beamsim_io PUBLIC plant_sim smartbeam_lcmtypes smartbeam_transport smartbeam_rt PRIVATE smartbeam_io smartbeam_wire m)

# The command channel's state machine (beamsim_latch.h): no I/O, no allocation; beamsim's two
# loops and its in-process test (tests/plant/beamsim/test_plant_latch.c) link it.
add_library(beamsim_latch STATIC beamsim_latch.c)
target_include_directories(beamsim_latch PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(beamsim_latch PUBLIC plant_sim smartbeam_lcmtypes)

# The process: options, clocks, the lockstep protocol (README.md).
add_executable(beamsim beamsim.c beamsim_options.c beamsim_wire.c beamsim_lockstep.c beamsim_realtime.c)
target_link_libraries(beamsim PRIVATE plant_sim beamsim_io beamsim_latch smartbeam_lcmtypes smartbeam_runtime m)
smartbeam_program(beamsim "simulated smart sandwich beam (plant) on the LCM or shm bus")
