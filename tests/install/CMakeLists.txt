# The installed package from outside (issue 15): find_package(smartbeam) and pkg-config smartbeam
# link the law and its loader from a temporary install prefix; the consumer checks the commands
# against the law's formula on the controller tests' default table. A sanitizer build installs
# instrumented libraries: their consumer is built with the same -fsanitize, which links the runtimes.
set(_consumer_flags "")
if(SMARTBEAM_SANITIZE)
  set(_consumer_flags "-fsanitize=address,undefined")
endif()
add_test(NAME install.consumer
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/run_install_test.sh ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR}
                 ${PROJECT_BINARY_DIR}/tests/controller/tables/default/gains.json "${_consumer_flags}")
set_tests_properties(install.consumer PROPERTIES FIXTURES_REQUIRED controller_tables TIMEOUT 300)

# What `cmake --install` puts in place (issue 16, item 5), installed by the test into a scratch
# DESTDIR: every program in bin/ answers --version with the same version (the build's, with its
# git commit) and exits 0; each has a man page in share/man/man1 that renders (man -l) and names
# every long option its --help lists; the service unit and the sysusers entry are there.
add_test(NAME install.programs
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_install.sh ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR}
                 ${CMAKE_INSTALL_PREFIX} ${CMAKE_INSTALL_BINDIR} ${CMAKE_INSTALL_MANDIR} ${CMAKE_INSTALL_DATADIR}
                 "$<IF:$<BOOL:${HELP2MAN}>,man,noman>")
set_tests_properties(install.programs PROPERTIES TIMEOUT 120)
