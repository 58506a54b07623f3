# Plant: the simulated beam. sim/ is the simulation library with no I/O (plant_sim: model loading
# and checks, CVODE and exact-ZOH integration, disturbances, DAQ effects); beamsim/ is the process
# that plays the beam on the bus. See README.md in this folder.
add_subdirectory(sim)
add_subdirectory(beamsim)
