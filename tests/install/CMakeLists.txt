# What `cmake --install` puts in place (issue 16, item 5), installed by the test into a scratch
# DESTDIR: every program in bin/ answers --version with the same version (the build's, with its
# git commit) and exits 0; each has a man page in share/man/man1 that renders (man -l) and names
# every long option its --help lists; the service unit and the sysusers entry are there.
add_test(NAME install.programs
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_install.sh ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR}
                 ${CMAKE_INSTALL_PREFIX} ${CMAKE_INSTALL_BINDIR} ${CMAKE_INSTALL_MANDIR} ${CMAKE_INSTALL_DATADIR}
                 "$<IF:$<BOOL:${HELP2MAN}>,man,noman>")
set_tests_properties(install.programs PROPERTIES TIMEOUT 120)
