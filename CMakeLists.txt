cmake_minimum_required(VERSION 3.25)
project(fulcrum VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(FULCRUM_BUILD_TESTS "Build the Catch2 test suite" ON)
option(FULCRUM_BUILD_BENCH "Build the Google Benchmark programs" ON)
# With clang: instrument everything for libFuzzer and AddressSanitizer and build fuzz/ only.
# Line tables only (enough for the sanitizers' stack traces): full -g made the fuzz build,
# which the test command runs first, about 50 s longer on 2 cores.
option(FULCRUM_FUZZ "Build the libFuzzer targets (clang)" OFF)

# Every dependency is a Debian 12 package, found on the system; nothing is downloaded.
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(nlohmann_json 3.11 REQUIRED)
find_package(LAPACK REQUIRED)
# libslicot-dev ships neither a CMake config nor headers: find the library by name.
find_library(SLICOT_LIBRARY NAMES slicot REQUIRED)

add_compile_options(-Wall -Wextra -Wpedantic)
if(FULCRUM_FUZZ)
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined -gline-tables-only -O1)
  add_link_options(-fsanitize=address,undefined)
endif()

add_subdirectory(core)
add_subdirectory(requests)
if(FULCRUM_FUZZ)
  add_subdirectory(fuzz)
  return()
endif()
add_subdirectory(server)
add_subdirectory(db)
add_subdirectory(cli)

# The dashboard's document root, build/web: web/ plus uPlot from node_modules, redone on every
# build (a few hundred KB) so an edit in web/ is served after `cmake --build`.
set(FULCRUM_WEB_ROOT "${CMAKE_BINARY_DIR}/web")
add_custom_target(web ALL
  COMMAND ${CMAKE_COMMAND} -DSRC=${PROJECT_SOURCE_DIR} -DDST=${FULCRUM_WEB_ROOT}
          -P ${PROJECT_SOURCE_DIR}/cmake/assemble_web.cmake
  COMMENT "Assembling the dashboard in ${FULCRUM_WEB_ROOT}")

if(FULCRUM_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(FULCRUM_BUILD_BENCH)
  add_subdirectory(bench)
endif()
