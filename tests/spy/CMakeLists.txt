# lcm-spy with the project's types (tools/lcm_spy.sh, smartbeam_types.jar of lcmtypes/): built and
# tested when Java is (SMARTBEAM_JAVA). DecodeLog and SpyProbe are compiled at build time.
# spy.jar:    the jar's classes, lcm_spy.sh's command line (no -Xincgc).
# spy.decode: lcm-spy's type lookup decodes a log of the real chain, every field as the Python decoder.
# spy.xvfb:   lcm-spy itself on an Xvfb display, a replayed loop: its channel table and last messages.
if(TARGET smartbeam_types_jar AND TARGET beamsim AND TARGET beamctl)
  set(classes ${CMAKE_CURRENT_BINARY_DIR}/classes)
  find_file(JCHART2D_JAR jchart2d.jar PATHS /usr/share/java NO_DEFAULT_PATH)
  set(_jchart ${JCHART2D_JAR})
  if(NOT JCHART2D_JAR)
    set(_jchart -)
  endif()
  add_custom_command(
    OUTPUT ${classes}/DecodeLog.class ${classes}/SpyProbe.class
    COMMAND ${Java_JAVAC_EXECUTABLE} -nowarn -encoding UTF-8 -cp ${LCM_JAR}:${SMARTBEAM_TYPES_JAR} -d ${classes}
            ${CMAKE_CURRENT_SOURCE_DIR}/DecodeLog.java ${CMAKE_CURRENT_SOURCE_DIR}/SpyProbe.java
    DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/DecodeLog.java ${CMAKE_CURRENT_SOURCE_DIR}/SpyProbe.java ${SMARTBEAM_TYPES_JAR}
            smartbeam_types_jar
    COMMENT "javac: tests/spy DecodeLog, SpyProbe"
    VERBATIM)
  add_custom_target(spy_probes ALL DEPENDS ${classes}/DecodeLog.class ${classes}/SpyProbe.class)
  foreach(suite IN ITEMS jar:JarTests decode:DecodeTests xvfb:XvfbTests)
    string(REPLACE ":" ";" _pair ${suite})
    list(GET _pair 0 _name)
    list(GET _pair 1 _class)
    add_test(NAME spy.${_name}
             COMMAND ${SMARTBEAM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_spy.py ${CMAKE_BINARY_DIR}/python ${PROJECT_SOURCE_DIR}
                     ${CMAKE_BINARY_DIR} ${Java_JAVA_EXECUTABLE} ${classes} ${SMARTBEAM_TYPES_JAR} ${LCM_JAR} ${_jchart} ${_class})
    set_tests_properties(spy.${_name} PROPERTIES TIMEOUT 300 LABELS spy SKIP_RETURN_CODE 77)
  endforeach()
endif()
