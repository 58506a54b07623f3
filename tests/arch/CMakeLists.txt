# Architecture checks on the source tree (no build output needed), with Debian's python3 and its
# standard library only; -B: no __pycache__ written into the source tree.
# arch.layers:     each #include of production code goes down the layers (the table is the folders'
#                  README.md "Layer:" lines: runtime < transport, wire < law < controller; plant-sim <
#                  plant; beamlog; beamgen sees the runtime only).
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
# folder's prefix (check_symbols.py, with the toolchain's nm; the prefixes are the folders' README.md
# "Layer:" lines): a library its own folder's, a program its folder's and those of the layers it may
# include. A target not built (SMARTBEAM_PARTS, SMARTBEAM_BUILD_GENERATOR) is left out, and said at
# configure time.
set(_libs smartbeam_lcmtypes smartbeam_transport smartbeam_wire smartbeam_io smartbeam_rt smartbeam_runtime
          smartbeam_canon controller_law controller_gains_load controller_io controller_seq controller_supervisor
          controller_notify plant_sim beamsim_io beamsim_latch beamlog_conv beamlog_tap beamgen_core cloop)
set(_progs beamctl beamsim beamlog beamrec beambridge beamgen beamgen_bench beamloop)
set(_lib_specs "")
set(_prog_specs "")
foreach(kind IN ITEMS lib prog)
  foreach(tgt IN LISTS _${kind}s)
    if(TARGET ${tgt})
      get_target_property(_dir ${tgt} SOURCE_DIR)
      file(RELATIVE_PATH _rel ${PROJECT_SOURCE_DIR} ${_dir})
      list(APPEND _${kind}_specs "$<TARGET_FILE:${tgt}>=${_rel}")
    else()
      message(STATUS "arch.symbols: ${tgt} is not built here, not checked")
    endif()
  endforeach()
endforeach()
add_test(NAME arch.symbols.selftest COMMAND ${SMARTBEAM_PYTHON} -B ${CMAKE_CURRENT_SOURCE_DIR}/check_symbols.py --self-test)
add_test(NAME arch.symbols COMMAND ${SMARTBEAM_PYTHON} -B ${CMAKE_CURRENT_SOURCE_DIR}/check_symbols.py
         --src ${PROJECT_SOURCE_DIR} --nm ${CMAKE_NM} ${_lib_specs} --programs ${_prog_specs})
set_tests_properties(arch.symbols.selftest arch.symbols PROPERTIES TIMEOUT 60 LABELS arch)
