# Architecture checks on the source tree (no build output needed), with Debian's python3 and its
# standard library only; -B: no __pycache__ written into the source tree.
# arch.layers:     each #include of production code goes down the layers (check_layers.py's table:
#                  runtime < wire < law < controller / plant / beamlog; beamgen sees runtime only).
# arch.duplicates: no block of six or more normalised lines appears twice in production code.
# *.selftest:      each checker against synthetic trees: it finds what it must, and only that.
foreach(check IN ITEMS layers duplicates)
  add_test(NAME arch.${check}.selftest
           COMMAND ${SMARTBEAM_PYTHON} -B ${CMAKE_CURRENT_SOURCE_DIR}/check_${check}.py --self-test)
  add_test(NAME arch.${check}
           COMMAND ${SMARTBEAM_PYTHON} -B ${CMAKE_CURRENT_SOURCE_DIR}/check_${check}.py ${PROJECT_SOURCE_DIR})
  set_tests_properties(arch.${check}.selftest arch.${check} PROPERTIES TIMEOUT 60 LABELS arch)
endforeach()

# arch.symbols: every global symbol of the project's static libraries and programs carries its
# part's prefix (check_symbols.py, with the toolchain's nm): a library its module's, a program its
# own and its libraries'; the generator (C++) its namespace beam::. A target not built
# (SMARTBEAM_PARTS, SMARTBEAM_BUILD_GENERATOR) is left out, and said at configure time.
set(_lib_prefix
    smartbeam_lcmtypes=smartbeam_ smartbeam_transport=sb_ smartbeam_wire=sb_ smartbeam_io=sb_ smartbeam_rt=sb_
    smartbeam_runtime=sb_ smartbeam_canon=sb_ controller_law=mrof_ controller_gains_load=mrof_ controller_io=ctl_
    controller_seq=ctl_ controller_supervisor=ctl_ controller_notify=ctl_ plant_sim=plant_ plant_io=plant_
    beamlog_conv=beamlog_ beamlog_tap=beamlog_ beamgen_core=beam::)
set(_prog_prefix
    beamctl=ctl_,mrof_,sb_,smartbeam_ beamsim=beamsim_,plant_,sb_,smartbeam_ beamlog=beamlog_,sb_,smartbeam_
    beamrec=beamlog_,sb_,smartbeam_ beambridge=beamlog_,sb_,smartbeam_ beamgen=beam::,sb_ beamgen_bench=beam::,sb_)
set(_specs "")
foreach(pair IN LISTS _lib_prefix _prog_prefix)
  string(REPLACE "=" ";" kv "${pair}")
  list(GET kv 0 tgt)
  list(GET kv 1 prefixes)
  if(TARGET ${tgt})
    list(APPEND _specs "$<TARGET_FILE:${tgt}>=${prefixes}")
  else()
    message(STATUS "arch.symbols: ${tgt} is not built here, not checked")
  endif()
endforeach()
add_test(NAME arch.symbols.selftest COMMAND ${SMARTBEAM_PYTHON} -B ${CMAKE_CURRENT_SOURCE_DIR}/check_symbols.py --self-test)
add_test(NAME arch.symbols COMMAND ${SMARTBEAM_PYTHON} -B ${CMAKE_CURRENT_SOURCE_DIR}/check_symbols.py --nm ${CMAKE_NM} ${_specs})
set_tests_properties(arch.symbols.selftest arch.symbols PROPERTIES TIMEOUT 60 LABELS arch)
