# The simulation library (layer "plant-sim": sees the runtime only, no bus, no threads): model
# loading and checks, CVODE and exact-ZOH integration, disturbances, DAQ effects.
add_library(plant_sim STATIC plant_model.c plant_model_check.c plant_sim.c plant_dist.c plant_daq.c)
target_include_directories(plant_sim PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(plant_sim
  PUBLIC SUNDIALS::cvode SUNDIALS::nvecserial SUNDIALS::sunlinsoldense SUNDIALS::sunmatrixdense m
  PRIVATE smartbeam_runtime)

# Simulated seconds per wall second, reduced/full x CVODE/ZOH, open loop, default scenario:
# bench_plant MODEL.json [REPEATS] [DURATION_S]. Not a test (figures depend on the machine).
add_executable(bench_plant bench_plant.c)
target_link_libraries(bench_plant PRIVATE plant_sim m)
smartbeam_bin(bench_plant)
