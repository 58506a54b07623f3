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
option(SMARTBEAM_WERROR "Treat warnings as errors" ON)

add_compile_options(-Wall -Wextra)
if(SMARTBEAM_WERROR)
  add_compile_options(-Werror)
endif()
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
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_path(SPECTRA_INCLUDE_DIR Spectra/SymGEigsShiftSolver.h REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(CLI11 2.1 REQUIRED)
pkg_check_modules(TOMLPP REQUIRED IMPORTED_TARGET tomlplusplus>=3.2)
find_package(OpenSSL REQUIRED COMPONENTS Crypto)

# Runtime (controller, plant, wire): found here so that a missing package fails at configure time.
find_package(SUNDIALS 6 REQUIRED COMPONENTS cvode nvecserial sunlinsoldense sunmatrixdense)
pkg_check_modules(LCM REQUIRED IMPORTED_TARGET lcm>=1.3)
find_program(LCM_GEN lcm-gen REQUIRED)
pkg_check_modules(CMOCKA REQUIRED IMPORTED_TARGET cmocka>=1.1)
pkg_check_modules(JANSSON REQUIRED IMPORTED_TARGET jansson>=2.13)

enable_testing()
# --version and man pages of every installed program (smartbeam_program)
include(tools/programs.cmake)

add_subdirectory(tools)
set(SMARTBEAM_PARTS "lcmtypes;controller;plant" CACHE STRING "Runtime parts to build (subset of lcmtypes;controller;plant)")
foreach(part IN ITEMS lcmtypes controller plant)
  if(part IN_LIST SMARTBEAM_PARTS AND EXISTS ${PROJECT_SOURCE_DIR}/${part}/CMakeLists.txt)
    add_subdirectory(${part})
  endif()
endforeach()
add_subdirectory(tests)
