# Compiler flags shared by every Lamina target.

# Warnings: every Lamina target links lamina::warnings; third-party headers are
# included as SYSTEM so their warnings do not count.
add_library(lamina_warnings INTERFACE)
add_library(lamina::warnings ALIAS lamina_warnings)
target_compile_options(lamina_warnings INTERFACE -Wall -Wextra -Wpedantic)
if(LAMINA_WERROR)
  target_compile_options(lamina_warnings INTERFACE -Werror)
endif()

# Sanitizers apply to the whole build (libraries, tests, binaries) so that
# every translation unit is instrumented the same way.
if(LAMINA_SANITIZE)
  string(REPLACE "," ";" _lamina_sanitizers "${LAMINA_SANITIZE}")
  foreach(_san IN LISTS _lamina_sanitizers)
    if(NOT _san MATCHES "^(address|undefined|thread|leak)$")
      message(FATAL_ERROR "LAMINA_SANITIZE: unknown sanitizer '${_san}' (address, undefined, thread, leak)")
    endif()
  endforeach()
  add_compile_options(-fsanitize=${LAMINA_SANITIZE} -fno-omit-frame-pointer -fno-sanitize-recover=all)
  # The sanitizers change GCC 12's inlining enough that it reports
  # maybe-uninitialized inside libstdc++ (std::regex's std::function) and
  # CGAL; the warning stays on, and fatal, in the ordinary -Werror build.
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    add_compile_options(-Wno-maybe-uninitialized)
  endif()
  add_link_options(-fsanitize=${LAMINA_SANITIZE})
endif()

if(LAMINA_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "LAMINA_FUZZ needs clang: configure with -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_C_COMPILER=clang")
  endif()
  # Coverage instrumentation everywhere; only the fuzz targets link libFuzzer's main.
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

# lamina_add_library(NAME SOURCES... [DEPS ...] [PRIVATE_DEPS ...])
# One library per top-level folder; headers sit beside sources and are
# included from the repository root ("reconstruct/forest.hpp").
function(lamina_add_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS;PRIVATE_DEPS" ${ARGN})
  add_library(${name} STATIC ${ARG_SOURCES})
  target_include_directories(${name} PUBLIC ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR}/generated)
  target_link_libraries(${name} PUBLIC ${ARG_DEPS} PRIVATE ${ARG_PRIVATE_DEPS} lamina::warnings)
  set_target_properties(${name} PROPERTIES POSITION_INDEPENDENT_CODE ON)
endfunction()

# lamina_add_executable(NAME SOURCES... DEPS ...)
function(lamina_add_executable name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} lamina::warnings)
endfunction()
