cmake_minimum_required(VERSION 3.25)
project(smartbeam VERSION 0.1.0 LANGUAGES C CXX)

# Active vibration control of a smart sandwich beam: offline generator (tools/),
# controller (controller/), plant (plant/), wire format (lcmtypes/).

set(CMAKE_C_STANDARD 11)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

option(SMARTBEAM_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
# Warnings are set per target (smartbeam_warnings, at the end of this file), -Werror only where
# asked: tools/run_tests.sh (the suite, and so CI) turns it on; a user's or a packager's build
# does not fail on a newer compiler's new warning.
option(SMARTBEAM_WERROR "Treat warnings as errors (tools/run_tests.sh and CI)" OFF)
# The runtime alone (controller, plant, wire, beamlog: C, LCM, SUNDIALS, jansson, OpenSSL) without
# the generator's C++ dependencies (Eigen, Spectra, CLI11, toml++, nlohmann_json). The tests need
# beamgen's tables: without the generator they are not built.
option(SMARTBEAM_BUILD_GENERATOR "Build beamgen, the offline generator (Eigen, Spectra, CLI11, toml++)" ON)
if(SMARTBEAM_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=address,undefined)
endif()
# libFuzzer harnesses (tests/fuzz, tools/run_fuzz.sh): clang only. Everything is built with
# coverage instrumentation, ASan and UBSan; the harnesses link libFuzzer.
option(SMARTBEAM_FUZZ "Build the libFuzzer harnesses of tests/fuzz (clang)" OFF)
if(SMARTBEAM_FUZZ)
  if(NOT CMAKE_C_COMPILER_ID MATCHES "Clang" OR NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "SMARTBEAM_FUZZ needs clang: configure with CC=clang CXX=clang++")
  endif()
  # FUZZING_BUILD_MODE_UNSAFE_FOR_PRODUCTION (the usual libFuzzer/OSS-Fuzz macro) only shortens
  # the shm transport's wait on a half-done channel claim; the gcc replay build (CI) keeps it.
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all
                      -DFUZZING_BUILD_MODE_UNSAFE_FOR_PRODUCTION)
  add_link_options(-fsanitize=address,undefined)
endif()

include(GNUInstallDirs)
find_package(PkgConfig REQUIRED)
find_package(Threads REQUIRED)

# Linear algebra and numerics (generator)
if(SMARTBEAM_BUILD_GENERATOR)
  find_package(Eigen3 3.4 REQUIRED NO_MODULE)
  find_path(SPECTRA_INCLUDE_DIR Spectra/SymGEigsShiftSolver.h REQUIRED)
  find_package(nlohmann_json 3.10 REQUIRED)
  find_package(CLI11 2.1 REQUIRED)
  pkg_check_modules(TOMLPP REQUIRED IMPORTED_TARGET tomlplusplus>=3.2)
endif()
find_package(OpenSSL REQUIRED COMPONENTS Crypto)

# Runtime (controller, plant, wire): found here so that a missing package fails at configure time.
find_package(SUNDIALS 6 REQUIRED COMPONENTS cvode nvecserial sunlinsoldense sunmatrixdense)
pkg_check_modules(LCM REQUIRED IMPORTED_TARGET lcm>=1.3)
find_program(LCM_GEN lcm-gen REQUIRED)
pkg_check_modules(JANSSON REQUIRED IMPORTED_TARGET jansson>=2.13)

# BUILD_TESTING (default ON); cmocka only for the tests
include(CTest)
if(BUILD_TESTING AND NOT SMARTBEAM_BUILD_GENERATOR)
  message(STATUS "SMARTBEAM_BUILD_GENERATOR is OFF: the tests (which need beamgen's tables) are not built")
endif()
set(SMARTBEAM_TESTS OFF)
if(BUILD_TESTING AND SMARTBEAM_BUILD_GENERATOR)
  set(SMARTBEAM_TESTS ON)
  pkg_check_modules(CMOCKA REQUIRED IMPORTED_TARGET cmocka>=1.1)
endif()
# --version and man pages of every installed program (smartbeam_program)
include(tools/programs.cmake)

add_subdirectory(tools)
set(SMARTBEAM_PARTS "lcmtypes;controller;plant" CACHE STRING "Runtime parts to build (subset of lcmtypes;controller;plant)")
foreach(part IN ITEMS lcmtypes controller plant)
  if(part IN_LIST SMARTBEAM_PARTS AND EXISTS ${PROJECT_SOURCE_DIR}/${part}/CMakeLists.txt)
    add_subdirectory(${part})
  endif()
endforeach()
if(SMARTBEAM_TESTS)
  add_subdirectory(tests)
endif()

# The installed package: find_package(smartbeam) gives smartbeam::law, smartbeam::gains (the table
# loader), smartbeam::transport, smartbeam::lcmtypes (and what they link: smartbeam::runtime,
# smartbeam::canon, smartbeam::schema); pkg-config smartbeam gives the same libraries.
include(CMakePackageConfigHelpers)
install(EXPORT smartbeamTargets NAMESPACE smartbeam:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/smartbeam)
configure_package_config_file(tools/cmake/smartbeamConfig.cmake.in ${PROJECT_BINARY_DIR}/smartbeamConfig.cmake
                              INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/smartbeam)
write_basic_package_version_file(${PROJECT_BINARY_DIR}/smartbeamConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/smartbeamConfig.cmake ${PROJECT_BINARY_DIR}/smartbeamConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/smartbeam)
# relocatable: the prefix is found from the .pc file's own place
file(RELATIVE_PATH SMARTBEAM_PC_TO_PREFIX /${CMAKE_INSTALL_LIBDIR}/pkgconfig /)
string(REGEX REPLACE "/$" "" SMARTBEAM_PC_TO_PREFIX "${SMARTBEAM_PC_TO_PREFIX}")
configure_file(tools/cmake/smartbeam.pc.in ${PROJECT_BINARY_DIR}/smartbeam.pc @ONLY)
install(FILES ${PROJECT_BINARY_DIR}/smartbeam.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)

# Warnings per target, on the project's own C and C++ targets (not the generated message code):
# -Wall -Wextra, and -Werror with SMARTBEAM_WERROR.
function(smartbeam_warnings dir)
  get_property(targets DIRECTORY ${dir} PROPERTY BUILDSYSTEM_TARGETS)
  foreach(t IN LISTS targets)
    get_target_property(type ${t} TYPE)
    if(type MATCHES "EXECUTABLE|STATIC_LIBRARY|SHARED_LIBRARY|OBJECT_LIBRARY" AND NOT t STREQUAL "smartbeam_lcmtypes")
      target_compile_options(${t} PRIVATE -Wall -Wextra $<$<BOOL:${SMARTBEAM_WERROR}>:-Werror>)
    endif()
  endforeach()
  get_property(subdirs DIRECTORY ${dir} PROPERTY SUBDIRECTORIES)
  foreach(d IN LISTS subdirs)
    smartbeam_warnings(${d})
  endforeach()
endfunction()
smartbeam_warnings(${PROJECT_SOURCE_DIR})
