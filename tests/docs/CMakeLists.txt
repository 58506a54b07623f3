# docs.links: every relative link (and anchor) of README.md, docs/**/*.md and the folders' README.md
# files resolves inside the source tree, and no file refers to a document outside the repository
# (check_links.py, Debian's python3 and its standard library only; no build output needed).
# docs.links.selftest: the checker against a synthetic tree.
add_test(NAME docs.links.selftest COMMAND ${SMARTBEAM_PYTHON} -B ${CMAKE_CURRENT_SOURCE_DIR}/check_links.py --self-test)
add_test(NAME docs.links COMMAND ${SMARTBEAM_PYTHON} -B ${CMAKE_CURRENT_SOURCE_DIR}/check_links.py ${PROJECT_SOURCE_DIR})
set_tests_properties(docs.links.selftest docs.links PROPERTIES TIMEOUT 60 LABELS docs)
