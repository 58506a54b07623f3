# LCM message types, generated at build time with lcm-gen (C). Headers are included as
# <smartbeam/lcmtypes/smartbeam_X_t.h>.
file(GLOB LCM_DEFS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.lcm)
set(gen_h ${CMAKE_CURRENT_BINARY_DIR}/include/smartbeam/lcmtypes)
set(gen_c ${CMAKE_CURRENT_BINARY_DIR}/src)
set(headers "")
set(sources "")
foreach(def IN LISTS LCM_DEFS)
  get_filename_component(name ${def} NAME_WE)
  list(APPEND headers ${gen_h}/${name}.h)
  list(APPEND sources ${gen_c}/${name}.c)
endforeach()
add_custom_command(
  OUTPUT ${headers} ${sources}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${gen_h} ${gen_c}
  COMMAND ${LCM_GEN} -c --c-hpath ${gen_h} --c-cpath ${gen_c} --cinclude smartbeam/lcmtypes ${LCM_DEFS}
  DEPENDS ${LCM_DEFS}
  COMMENT "lcm-gen: C types from lcmtypes/*.lcm"
  VERBATIM)
add_library(smartbeam_lcmtypes STATIC ${sources} ${headers})
set_target_properties(smartbeam_lcmtypes PROPERTIES POSITION_INDEPENDENT_CODE ON)
# generated code: not ours to warn about
target_compile_options(smartbeam_lcmtypes PRIVATE -Wno-unused-parameter -Wno-error)
target_include_directories(smartbeam_lcmtypes PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_BINARY_DIR}/include>
                                                     $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(smartbeam_lcmtypes PUBLIC PkgConfig::LCM)
install(FILES ${headers} DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/smartbeam/lcmtypes)
install(FILES ${LCM_DEFS} DESTINATION ${CMAKE_INSTALL_DATADIR}/smartbeam/lcmtypes)

add_subdirectory(runtime)
add_subdirectory(transport)

# The messages on the wire without allocation (sb_wire.h): the decoders of both processes' I/O
# threads and the fuzz harnesses, the command's encoder.
add_library(smartbeam_wire STATIC sb_wire.c)
target_include_directories(smartbeam_wire PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}>
                                                 $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/smartbeam>)
target_link_libraries(smartbeam_wire PUBLIC smartbeam_lcmtypes PRIVATE smartbeam_rt)

# Exported (find_package(smartbeam), the top-level CMakeLists): the message types and the transport
# for a program of one's own on the bus, and what the controller's exported libraries link.
set_target_properties(smartbeam_lcmtypes PROPERTIES EXPORT_NAME lcmtypes)
set_target_properties(smartbeam_transport PROPERTIES EXPORT_NAME transport)
set_target_properties(smartbeam_schema PROPERTIES EXPORT_NAME schema)
set_target_properties(smartbeam_canon PROPERTIES EXPORT_NAME canon)
set_target_properties(smartbeam_runtime PROPERTIES EXPORT_NAME runtime)
set_target_properties(smartbeam_wire PROPERTIES EXPORT_NAME wire)
set_target_properties(smartbeam_rt PROPERTIES EXPORT_NAME rt)
foreach(t IN ITEMS lcmtypes transport schema canon runtime wire)
  add_library(smartbeam::${t} ALIAS smartbeam_${t})
endforeach()
install(TARGETS smartbeam_lcmtypes smartbeam_transport smartbeam_schema smartbeam_canon smartbeam_runtime smartbeam_wire smartbeam_rt
        EXPORT smartbeamTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(FILES transport/sb_transport.h sb_wire.h DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/smartbeam)

# Java types for lcm-spy (tools/lcm_spy.sh): lcm-gen --java, compiled against Debian's lcm.jar
# (liblcm-java) into smartbeam_types.jar, installed to share/java. lcm-spy finds a type on its
# class path by fingerprint, so this jar on the path is what lets it decode the project's messages.
set(SMARTBEAM_JAVA AUTO CACHE STRING "Build smartbeam_types.jar for lcm-spy: ON, OFF, or AUTO (when javac, jar and lcm.jar are found)")
set_property(CACHE SMARTBEAM_JAVA PROPERTY STRINGS AUTO ON OFF)
set(SMARTBEAM_TYPES_JAR "")
if(NOT SMARTBEAM_JAVA STREQUAL "OFF")
  find_package(Java 11 COMPONENTS Development)
  pkg_check_modules(LCM_JAVA QUIET lcm-java)
  if(LCM_JAVA_FOUND)
    pkg_get_variable(_lcm_cp lcm-java classpath)
  endif()
  find_file(LCM_JAR lcm.jar HINTS ${_lcm_cp} PATHS /usr/share/java NO_DEFAULT_PATH)
  if(Java_JAVAC_EXECUTABLE AND Java_JAR_EXECUTABLE AND LCM_JAR)
    set(jdir ${CMAKE_CURRENT_BINARY_DIR}/java)
    set(SMARTBEAM_TYPES_JAR ${CMAKE_CURRENT_BINARY_DIR}/smartbeam_types.jar)
    set(jsrc "")
    foreach(def IN LISTS LCM_DEFS)
      get_filename_component(name ${def} NAME_WE)
      string(REGEX REPLACE "^smartbeam_" "" name ${name})
      list(APPEND jsrc ${jdir}/src/smartbeam/${name}.java)
    endforeach()
    add_custom_command(
      OUTPUT ${SMARTBEAM_TYPES_JAR}
      COMMAND ${CMAKE_COMMAND} -E rm -rf ${jdir}
      COMMAND ${LCM_GEN} --java --jpath ${jdir}/src ${LCM_DEFS}
      COMMAND ${Java_JAVAC_EXECUTABLE} -nowarn -encoding UTF-8 --release 11 -cp ${LCM_JAR} -d ${jdir}/classes ${jsrc}
      COMMAND ${Java_JAR_EXECUTABLE} cf ${SMARTBEAM_TYPES_JAR} -C ${jdir}/classes .
      DEPENDS ${LCM_DEFS}
      COMMENT "lcm-gen --java + javac: smartbeam_types.jar (the message types for lcm-spy)"
      VERBATIM)
    add_custom_target(smartbeam_types_jar ALL DEPENDS ${SMARTBEAM_TYPES_JAR})
    install(FILES ${SMARTBEAM_TYPES_JAR} DESTINATION ${CMAKE_INSTALL_DATADIR}/java)
    message(STATUS "smartbeam_types.jar for lcm-spy: ${Java_JAVAC_EXECUTABLE}, ${LCM_JAR}")
  elseif(SMARTBEAM_JAVA STREQUAL "ON")
    message(FATAL_ERROR "SMARTBEAM_JAVA=ON: javac/jar (default-jdk-headless) or lcm.jar (liblcm-java) not found")
  else()
    message(STATUS "smartbeam_types.jar not built: javac/jar (default-jdk-headless) or lcm.jar (liblcm-java) not found")
  endif()
endif()
set(SMARTBEAM_TYPES_JAR ${SMARTBEAM_TYPES_JAR} CACHE INTERNAL "the project's Java types for lcm-spy, when built")
if(SMARTBEAM_TYPES_JAR)
  # lcm-spy with these types, installed as a command (it finds the jar in ../share/java)
  install(PROGRAMS ${PROJECT_SOURCE_DIR}/tools/lcm_spy.sh DESTINATION ${CMAKE_INSTALL_BINDIR} RENAME smartbeam-lcm-spy)
  smartbeam_script_man(smartbeam-lcm-spy "lcm-spy with the smartbeam message types"
                       DEPENDS ${SMARTBEAM_TYPES_JAR} COMMAND ${PROJECT_SOURCE_DIR}/tools/lcm_spy.sh)
endif()
