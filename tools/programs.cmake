# Every installed program: one version (tools/version.cmake writes smartbeam_version.h at each
# build from project(VERSION) and the git commit) and a man page generated from its --help by
# help2man, installed to share/man/man1. Included by the top CMakeLists.txt.

set(SMARTBEAM_VERSION_H ${PROJECT_BINARY_DIR}/generated/smartbeam_version.h)
add_custom_target(smartbeam_version_h
                  COMMAND ${CMAKE_COMMAND} -E make_directory ${PROJECT_BINARY_DIR}/python/smartbeam
                  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DOUT=${SMARTBEAM_VERSION_H}
                          -DPY_OUT=${PROJECT_BINARY_DIR}/python/smartbeam/_version.py
                          -DSH_OUT=${PROJECT_BINARY_DIR}/generated/smartbeam_version.sh
                          -DVERSION=${PROJECT_VERSION} -P ${PROJECT_SOURCE_DIR}/tools/version.cmake
                  BYPRODUCTS ${SMARTBEAM_VERSION_H} ${PROJECT_BINARY_DIR}/python/smartbeam/_version.py
                             ${PROJECT_BINARY_DIR}/generated/smartbeam_version.sh VERBATIM)
# the scripts' version (tools/lcm_spy.sh reads it beside its prefix)
install(FILES ${PROJECT_BINARY_DIR}/generated/smartbeam_version.sh DESTINATION ${CMAKE_INSTALL_DATADIR}/smartbeam)
# what links smartbeam_version is built after the header (CMake follows an INTERFACE library's
# dependencies in its place)
add_library(smartbeam_version INTERFACE)
target_include_directories(smartbeam_version INTERFACE ${PROJECT_BINARY_DIR}/generated)
add_dependencies(smartbeam_version smartbeam_version_h)

find_program(HELP2MAN help2man)
if(NOT HELP2MAN)
  message(WARNING "help2man not found: no man pages are generated or installed (tools/install_deps.sh)")
endif()

# smartbeam_bin(TARGET...): the programs a user runs from the build tree, the benchmarks and the
# test peers they drive among them, all in one folder, build/bin/ (beamgen, beamctl, beamsim, ...,
# bench_step, bench_plant, fake_plant), whatever source folder they are made in.
function(smartbeam_bin)
  set_target_properties(${ARGN} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
endfunction()

# smartbeam_program(TARGET "what it is, for the man page's NAME line"): TARGET gets --version's
# header, is installed to bin/, and its man page TARGET.1 is generated from TARGET --help by
# help2man into build/man/ and installed. The page carries the version number only (what
# --version prints before "+g"), not the commit: it changes with the options, not with each commit.
function(smartbeam_program target description)
  target_link_libraries(${target} PRIVATE smartbeam_version)
  smartbeam_bin(${target})
  install(TARGETS ${target} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
  if(HELP2MAN)
    set(man ${PROJECT_BINARY_DIR}/man/${target}.1)
    add_custom_command(OUTPUT ${man}
                       COMMAND ${CMAKE_COMMAND} -E make_directory ${PROJECT_BINARY_DIR}/man
                       COMMAND ${HELP2MAN} --no-info --name=${description}
                               "--version-string=${target} (smartbeam) ${PROJECT_VERSION}" --output=${man}
                               $<TARGET_FILE:${target}>
                       DEPENDS ${target} COMMENT "help2man ${target}" VERBATIM)
    add_custom_target(${target}_man ALL DEPENDS ${man})
    install(FILES ${man} DESTINATION ${CMAKE_INSTALL_MANDIR}/man1)
  endif()
endfunction()

# smartbeam_script_man(NAME "description" DEPENDS target... COMMAND cmd...): the man page of an
# installed script or Python command NAME, generated as smartbeam_program's from `cmd --help`
# (run from the build tree through a wrapper in build/man/bin/) and installed.
function(smartbeam_script_man name description)
  cmake_parse_arguments(S "" "" "DEPENDS;COMMAND" ${ARGN})
  if(NOT HELP2MAN)
    return()
  endif()
  set(wrapper ${PROJECT_BINARY_DIR}/man/bin/${name})
  list(JOIN S_COMMAND "\" \"" cmdline)
  file(GENERATE OUTPUT ${wrapper} CONTENT "#!/bin/sh\nexec \"${cmdline}\" \"$@\"\n"
       FILE_PERMISSIONS OWNER_READ OWNER_WRITE OWNER_EXECUTE GROUP_READ GROUP_EXECUTE WORLD_READ WORLD_EXECUTE)
  set(man ${PROJECT_BINARY_DIR}/man/${name}.1)
  add_custom_command(OUTPUT ${man}
                     COMMAND ${CMAKE_COMMAND} -E make_directory ${PROJECT_BINARY_DIR}/man
                     COMMAND ${HELP2MAN} --no-info --name=${description}
                             "--version-string=${name} (smartbeam) ${PROJECT_VERSION}" --output=${man} ${wrapper}
                     DEPENDS ${S_DEPENDS} ${wrapper} COMMENT "help2man ${name}" VERBATIM)
  add_custom_target(${name}_man ALL DEPENDS ${man})
  install(FILES ${man} DESTINATION ${CMAKE_INSTALL_MANDIR}/man1)
endfunction()
