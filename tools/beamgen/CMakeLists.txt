configure_file(paths.hpp.in ${CMAKE_CURRENT_BINARY_DIR}/paths.hpp @ONLY)

add_library(beamgen_core STATIC fe.cpp model.cpp mrof.cpp config.cpp output.cpp verify.cpp)
target_include_directories(beamgen_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} PRIVATE ${CMAKE_CURRENT_BINARY_DIR})
target_include_directories(beamgen_core SYSTEM PUBLIC ${SPECTRA_INCLUDE_DIR})
target_link_libraries(beamgen_core PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json PkgConfig::TOMLPP
                      PRIVATE smartbeam_canon)

add_executable(beamgen main.cpp)
target_link_libraries(beamgen PRIVATE beamgen_core CLI11::CLI11)

add_executable(beamgen_bench bench.cpp)
target_link_libraries(beamgen_bench PRIVATE beamgen_core CLI11::CLI11)

smartbeam_program(beamgen "model and MROF-DSMC gain table generator of the smart beam")
smartbeam_bin(beamgen_bench)
