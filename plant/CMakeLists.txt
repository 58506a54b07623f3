# Plant: the simulated beam. A simulation library with no I/O (plant_sim: model loading and
# checks, CVODE and exact-ZOH integration, disturbances, DAQ effects) and the process beamsim
# that plays the beam on the LCM bus. See README.md in this folder.

add_library(plant_sim STATIC plant_model.c plant_model_check.c plant_sim.c plant_dist.c plant_daq.c)
target_include_directories(plant_sim PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(plant_sim
  PUBLIC SUNDIALS::cvode SUNDIALS::nvecserial SUNDIALS::sunlinsoldense SUNDIALS::sunmatrixdense m
  PRIVATE smartbeam_runtime)

find_package(Threads REQUIRED)

# The I/O thread of beamsim (transport in and out, off the simulation loop).
add_library(plant_io STATIC plant_io.c)
target_include_directories(plant_io PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(plant_io PUBLIC smartbeam_lcmtypes smartbeam_transport smartbeam_rt PRIVATE smartbeam_io smartbeam_wire m)

# The process: options, clocks, the lockstep protocol (README.md).
add_executable(beamsim beamsim.c beamsim_options.c beamsim_wire.c beamsim_latch.c beamsim_lockstep.c beamsim_realtime.c)
target_link_libraries(beamsim PRIVATE plant_sim plant_io smartbeam_lcmtypes smartbeam_runtime m)
smartbeam_program(beamsim "simulated smart sandwich beam (plant) on the LCM or shm bus")

# Simulated seconds per wall second, reduced/full x CVODE/ZOH, open loop, default scenario:
# bench_plant MODEL.json [REPEATS] [DURATION_S]. Not a test (figures depend on the machine).
add_executable(bench_plant bench_plant.c)
target_link_libraries(bench_plant PRIVATE plant_sim m)
