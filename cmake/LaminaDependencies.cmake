# Every dependency comes from a Debian 12 package; scripts/install-deps names them.
find_package(Threads REQUIRED)
find_package(PkgConfig REQUIRED)

find_package(Boost 1.74 REQUIRED COMPONENTS program_options)  # Asio, Beast (header-only); Program_options
find_package(OpenSSL 3 REQUIRED)                       # libssl-dev: libcrypto's SHA-256 and CSPRNG for tokens
find_package(ZLIB REQUIRED)                            # zlib1g-dev: the journal's CRC-32
add_library(lamina_boost INTERFACE)
target_include_directories(lamina_boost SYSTEM INTERFACE ${Boost_INCLUDE_DIRS})
target_compile_definitions(lamina_boost INTERFACE BOOST_ASIO_NO_DEPRECATED BOOST_ALLOW_DEPRECATED_HEADERS)
target_link_libraries(lamina_boost INTERFACE Threads::Threads)
add_library(lamina::boost ALIAS lamina_boost)

pkg_check_modules(MODBUS REQUIRED IMPORTED_TARGET libmodbus)   # libmodbus-dev

find_package(spdlog REQUIRED)                          # libspdlog-dev (with libfmt-dev)
find_package(nlohmann_json 3.10 REQUIRED)              # nlohmann-json3-dev
find_package(tomlplusplus QUIET)                       # libtomlplusplus-dev
if(NOT TARGET tomlplusplus::tomlplusplus)
  find_path(TOMLPP_INCLUDE_DIR toml++/toml.h REQUIRED)
  add_library(tomlplusplus::tomlplusplus INTERFACE IMPORTED)
  target_include_directories(tomlplusplus::tomlplusplus SYSTEM INTERFACE ${TOMLPP_INCLUDE_DIR})
endif()

# CGAL is header-only and slow to compile: link lamina::cgal only PRIVATE, from
# the .cpp files of reconstruct/ and sim/ that need it.
find_package(CGAL REQUIRED)                            # libcgal-dev
add_library(lamina_cgal INTERFACE)
target_link_libraries(lamina_cgal INTERFACE CGAL::CGAL)
target_compile_definitions(lamina_cgal INTERFACE CGAL_DISABLE_ROUNDING_MATH_CHECK=1)
# GCC 12 reports maybe-uninitialized from inside CGAL's boost::optional code
# (e.g. Point_inside_vertical_ray_cast) once sanitizers change inlining; the
# warning is not ours to fix and -Werror would stop the build on it.
target_compile_options(lamina_cgal INTERFACE $<$<CXX_COMPILER_ID:GNU>:-Wno-maybe-uninitialized>)
add_library(lamina::cgal ALIAS lamina_cgal)

# Eigen (libeigen3-dev): the inspection's best-fit solve (reconstruct/best_fit.cpp only).
find_package(Eigen3 3.3 REQUIRED NO_MODULE)

if(LAMINA_TESTS)
  find_package(GTest REQUIRED)                         # libgtest-dev, libgmock-dev
endif()
if(LAMINA_BENCH)
  find_package(benchmark REQUIRED)                     # libbenchmark-dev
endif()
