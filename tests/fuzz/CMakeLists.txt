# Fuzz harnesses (libFuzzer) for every decoder and file loader, and their corpus replay.
#
# Always: fuzz_replay_<harness>, the harness linked with replay_main.c, and the test
# fuzz.replay.<harness> that runs it on corpus/<harness>/ (every seed without a crash; "ok-*"
# seeds accepted, "bad-*" seeds rejected). With -DSMARTBEAM_FUZZ=ON (clang; everything is then
# built with coverage, ASan and UBSan): fuzz_<harness>, the libFuzzer binary, and the target
# fuzz_all. tools/run_fuzz.sh builds and runs them.
#
# Harness              code under test
#   ctl_batch          ctl_decode_batch (controller/service/ctl_io.c)
#   ctl_sample         ctl_decode_sample and the per-sample period assembly (controller/service/ctl_io.c)
#   plant_cmd          beamsim_io_decode_cmd (plant/beamsim/beamsim_io.c)
#   gains_json         mrof_gains_load_buffer (controller/law/mrof_gains_load.c)
#   model_json         plant_model_load_buffer (plant/sim/plant_model.c)
#   beamgen_config     beam::load_config_text (tools/beamgen/config.cpp)
#   beamlog            LCM log reading and beamlog's per-event decoding (tools/beamlog/beamlog.c)
#   shm                sb_shm attach checks and read path (lcmtypes/transport/sb_shm.c)

add_custom_target(fuzz_all)

# fuzz_harness(NAME SOURCES... [LIBS libs...] [INCLUDES dirs...])
function(fuzz_harness name)
  cmake_parse_arguments(F "" "" "SOURCES;LIBS;INCLUDES" ${ARGN})
  foreach(lib IN LISTS F_LIBS)
    if(lib MATCHES "^(controller_|plant_|smartbeam_)" AND NOT TARGET ${lib})
      message(STATUS "fuzz: ${name} skipped (${lib} not built, see SMARTBEAM_PARTS)")
      return()
    endif()
  endforeach()
  set(targets fuzz_replay_${name})
  if(SMARTBEAM_FUZZ)
    list(APPEND targets fuzz_${name})
  endif()
  foreach(t IN LISTS targets)
    if(t STREQUAL "fuzz_${name}")
      add_executable(${t} ${F_SOURCES} fuzz_common.c)
      target_link_options(${t} PRIVATE -fsanitize=fuzzer)
      add_dependencies(fuzz_all ${t})
    else()
      add_executable(${t} ${F_SOURCES} fuzz_common.c replay_main.c)
    endif()
    target_include_directories(${t} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${F_INCLUDES})
    target_link_libraries(${t} PRIVATE ${F_LIBS})
  endforeach()
  add_test(NAME fuzz.replay.${name} COMMAND fuzz_replay_${name} ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name})
endfunction()

# the controller's input path through its headers (ctl_decode.h: the decoders and a detached I/O
# instance fed message by message)
fuzz_harness(ctl_batch SOURCES fuzz_ctl_batch.c LIBS controller_io)
fuzz_harness(ctl_sample SOURCES fuzz_ctl_sample.c LIBS controller_io)
fuzz_harness(plant_cmd SOURCES fuzz_plant_cmd.c LIBS beamsim_io plant_sim m)
fuzz_harness(gains_json SOURCES fuzz_gains_json.c LIBS controller_gains_load)
fuzz_harness(model_json SOURCES fuzz_model_json.c LIBS plant_sim smartbeam_runtime m)
# config.cpp alone (not beamgen_core: the loader needs none of the numerics)
set(bg ${PROJECT_SOURCE_DIR}/tools/beamgen)
fuzz_harness(beamgen_config SOURCES fuzz_beamgen_config.cpp ${bg}/config.cpp
             INCLUDES ${bg} ${PROJECT_BINARY_DIR}/tools/beamgen LIBS Eigen3::Eigen PkgConfig::TOMLPP)
fuzz_harness(beamlog SOURCES fuzz_beamlog.c LIBS beamlog_conv)
fuzz_harness(shm SOURCES fuzz_shm.c LIBS smartbeam_transport)

# Writes the binary seeds (make_corpus.sh runs it).
if(TARGET smartbeam_transport AND TARGET smartbeam_lcmtypes)
  add_executable(fuzz_gen_seeds gen_seeds.c)
  target_link_libraries(fuzz_gen_seeds PRIVATE smartbeam_lcmtypes smartbeam_transport PkgConfig::LCM m)
endif()
