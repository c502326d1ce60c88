cmake_minimum_required(VERSION 3.20)
project(soilbox VERSION 0.1.0 LANGUAGES CXX)

option(SOILBOX_WERROR "Treat warnings as errors" OFF)
option(SOILBOX_SANITIZE "Build with address and undefined-behaviour sanitizers (float-cast-overflow included)" OFF)
# A sanitizer list of its own, e.g. "thread" (tools/run-sanitizers); overrides SOILBOX_SANITIZE.
set(SOILBOX_SANITIZERS "" CACHE STRING "Comma-separated -fsanitize= list, e.g. thread")
option(SOILBOX_BUILD_FUZZERS "Build the libFuzzer targets in fuzz/ (clang only)" OFF)
option(SOILBOX_BUILD_TESTS "Build the GoogleTest suite" ${PROJECT_IS_TOP_LEVEL})
option(SOILBOX_BUILD_BENCHMARKS "Build the Google Benchmark programs" ${PROJECT_IS_TOP_LEVEL})
option(SOILBOX_BUILD_PYTHON "Build the Python module (pybind11) in python/" ${PROJECT_IS_TOP_LEVEL})
# The interpreter the module is built for and pytest runs with: Debian's, whatever python is first
# on PATH, so every machine builds against the same one.
set(SOILBOX_PYTHON "/usr/bin/python3" CACHE FILEPATH "Python the module is built for and tested with")

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

# Shared compile flags. -ffp-contract=off keeps results bit-identical whatever the optimiser
# fuses; determinism is a feature (same build, scene and replay -> same output).
add_library(soilbox_flags INTERFACE)
target_compile_options(soilbox_flags INTERFACE -Wall -Wextra -Wpedantic -ffp-contract=off)
if(SOILBOX_WERROR)
  target_compile_options(soilbox_flags INTERFACE -Werror)
endif()
# GCC's and clang's "undefined" leave out float-cast-overflow (a double too large for its int):
# named here. Every report is an error (-fno-sanitize-recover), so a test that meets one fails.
set(soilbox_sanitizers "")
if(SOILBOX_SANITIZERS)
  set(soilbox_sanitizers "${SOILBOX_SANITIZERS}")
elseif(SOILBOX_SANITIZE)
  set(soilbox_sanitizers "address,undefined,float-cast-overflow")
endif()
if(soilbox_sanitizers)
  target_compile_options(soilbox_flags INTERFACE -fsanitize=${soilbox_sanitizers}
                         -fno-sanitize-recover=all -fno-omit-frame-pointer)
  target_link_options(soilbox_flags INTERFACE -fsanitize=${soilbox_sanitizers})
endif()
if(SOILBOX_BUILD_FUZZERS)
  # Coverage for libFuzzer in every library of ours (the fuzz targets add the fuzzer's main).
  target_compile_options(soilbox_flags INTERFACE -fsanitize=fuzzer-no-link)
endif()

include(GNUInstallDirs)
find_package(PkgConfig REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(Threads REQUIRED)
# Bullet's CMake config has broken relative paths on Debian; its pkg-config module is sound.
pkg_check_modules(BULLET REQUIRED IMPORTED_TARGET bullet-float64)
pkg_check_modules(OSMESA REQUIRED IMPORTED_TARGET osmesa)
find_package(tomlplusplus REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(CLI11 REQUIRED)

add_subdirectory(soil)
add_subdirectory(vehicle)
add_subdirectory(src)
include(cmake/Install.cmake)

if(SOILBOX_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
# After the tests: the module's pytest suite is a ctest case.
if(SOILBOX_BUILD_PYTHON)
  add_subdirectory(python)
endif()
if(SOILBOX_BUILD_FUZZERS)
  add_subdirectory(fuzz)
endif()
if(SOILBOX_BUILD_BENCHMARKS)
  add_subdirectory(tools/bench)
endif()
