# The installed package from outside (issue 15): find_package(smartbeam) and pkg-config smartbeam
# link the law and its loader from a temporary install prefix; the consumer checks the commands
# against the law's formula on the controller tests' default table.
add_test(NAME install.consumer
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/run_install_test.sh ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR}
                 ${PROJECT_BINARY_DIR}/tests/controller/tables/default/gains.json)
set_tests_properties(install.consumer PROPERTIES FIXTURES_REQUIRED controller_tables TIMEOUT 300)
