cmake_minimum_required(VERSION 3.25)
project(lamina VERSION 0.1.0 DESCRIPTION "Live 3D scanning from a CMM or digitizer arm" LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

option(LAMINA_WERROR "Treat compiler warnings as errors (CI turns this on)" OFF)
set(LAMINA_SANITIZE "" CACHE STRING "Comma list of sanitizers, e.g. address,undefined")
option(LAMINA_FUZZ "Build the libFuzzer targets under tests/fuzz (needs clang)" OFF)
option(LAMINA_BENCH "Build the Google Benchmark programs under tests/bench" ON)
option(LAMINA_TESTS "Build the GoogleTest suites under tests/" ON)

find_program(LAMINA_CCACHE ccache)
if(LAMINA_CCACHE AND NOT CMAKE_CXX_COMPILER_LAUNCHER)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${LAMINA_CCACHE})
  set(CMAKE_C_COMPILER_LAUNCHER ${LAMINA_CCACHE})
endif()

include(cmake/LaminaOptions.cmake)
include(cmake/LaminaDependencies.cmake)
include(cmake/LaminaData.cmake)

configure_file(cmake/version.hpp.in ${PROJECT_BINARY_DIR}/generated/lamina/version.hpp @ONLY)

# Libraries, in dependency order (docs/ARCHITECTURE.md, folders).
add_subdirectory(reconstruct)
add_subdirectory(drivers)
add_subdirectory(sim)
add_subdirectory(protocol)
add_subdirectory(protocol/view)
add_subdirectory(daemon)

if(LAMINA_TESTS OR LAMINA_BENCH OR LAMINA_FUZZ)
  enable_testing()
  add_subdirectory(tests)
endif()
