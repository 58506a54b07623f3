# An outside project using an installed smartbeam: find_package(smartbeam) and the law with its
# table loader (tests/install/run_install_test.sh builds it against a temporary prefix).
cmake_minimum_required(VERSION 3.25)
project(smartbeam_consumer LANGUAGES C)
find_package(smartbeam 0.1 REQUIRED)
add_executable(law_consumer law_consumer.c)
target_link_libraries(law_consumer PRIVATE smartbeam::gains smartbeam::law)
