cmake_minimum_required(VERSION 3.25)
project(fulcrum VERSION 0.1.0 LANGUAGES C CXX)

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
# Unity builds: a target's .cpp files compiled 8 to a translation unit, so Eigen's, Beast's,
# nlohmann-json's and Catch2's templates are parsed and instantiated once per 8 files instead of
# once per file. On the 2-core CI this is most of the build (measured in the README). A target
# whose files each define the same helper names opts out (UNITY_BUILD OFF beside it).
option(FULCRUM_UNITY_BUILD "Compile each target's sources in batches (unity build)" ON)
set(CMAKE_UNITY_BUILD ${FULCRUM_UNITY_BUILD})
set(FULCRUM_UNITY_BATCH_SIZE 8 CACHE STRING "Source files per unity translation unit")
set(CMAKE_UNITY_BUILD_BATCH_SIZE ${FULCRUM_UNITY_BATCH_SIZE})

# Every dependency is a Debian 12 package, found on the system; nothing is downloaded.
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(nlohmann_json 3.11 REQUIRED)
# BLAS, LAPACK and SLICOT: the reference BLAS and LAPACK, linked statically from the files
# that libblas-dev and liblapack-dev install under blas/ and lapack/, and SLICOT's static
# library (libslicot.so would load libblas.so.3 itself). Not find_package(LAPACK) or -lblas:
# those resolve to libblas.so.3 / liblapack.so.3, which Debian's alternatives point at
# OpenBLAS as soon as libopenblas0 is installed (numpy, R and others pull it in). OpenBLAS
# starts a thread per core when it is loaded and lets them spin after each call; our
# matrices are 4 x 4 to 10 x 10, so those threads only cost (kernel time in every fast run),
# and its CPU-specific kernels could move the last bits of results the tests pin. Static
# archives make every binary the same whatever the alternatives select on the machine that
# runs it; tests/core/runtime/blas_threads_test.cpp fails if a threaded BLAS gets loaded
# (Ceres' own libblas.so.3: below).
# (The normal variables below shadow any cached SLICOT_LIBRARY of an older build directory.)
set(FULCRUM_LIBDIR /usr/lib/${CMAKE_LIBRARY_ARCHITECTURE})
find_file(FULCRUM_REFERENCE_LAPACK liblapack.a PATHS ${FULCRUM_LIBDIR}/lapack NO_DEFAULT_PATH)
find_file(FULCRUM_REFERENCE_BLAS libblas.a PATHS ${FULCRUM_LIBDIR}/blas NO_DEFAULT_PATH)
find_file(FULCRUM_SLICOT_STATIC libslicot.a PATHS ${FULCRUM_LIBDIR} NO_DEFAULT_PATH)
if(NOT FULCRUM_REFERENCE_LAPACK OR NOT FULCRUM_REFERENCE_BLAS OR NOT FULCRUM_SLICOT_STATIC)
  message(FATAL_ERROR "the static reference BLAS/LAPACK or SLICOT is missing: "
                      "apt-get install libblas-dev liblapack-dev libslicot-dev gfortran (scripts/install-deps.sh)")
endif()
set(SLICOT_LIBRARY ${FULCRUM_SLICOT_STATIC})
# gfortran's runtime (found by the compiler driver in GCC's own directory) and libm after them.
set(LAPACK_LIBRARIES ${FULCRUM_REFERENCE_LAPACK} ${FULCRUM_REFERENCE_BLAS} gfortran m)
# The shared libraries that load libblas.so.3 and liblapack.so.3 themselves: Debian's Ceres
# (core/identify) needs liblapack.so.3, and its CHOLMOD and SPQR both, found through their
# RUNPATH $ORIGIN, i.e. /usr/lib/<arch>/libblas.so.3, the alternatives' link: OpenBLAS on a
# machine with numpy or scipy, whose threads start when it is mapped, before main (so neither
# a call at start-up nor an environment set in main can stop them; a re-exec with
# OPENBLAS_NUM_THREADS=1 could, at the cost of a second start of every process and of OpenBLAS
# still in it). Instead the loader never picks OpenBLAS: every program names the reference
# libblas.so.3 and liblapack.so.3 itself (NEEDED, at the end of its link line, so that the
# static archives above still resolve our own calls), and finds them through a DT_RPATH
# (--disable-new-dtags) on their own directories. The program's NEEDED are mapped before any
# library's, so a library's later request for libblas.so.3 gets the one mapped already; and a
# DT_RPATH, unlike a DT_RUNPATH, is searched before LD_LIBRARY_PATH, so neither the
# alternatives nor LD_LIBRARY_PATH bring OpenBLAS in (the suite's "OpenBLAS on the library
# path" test runs blas_threads_test with LD_LIBRARY_PATH on OpenBLAS's directory).
find_file(FULCRUM_REFERENCE_BLAS_SO libblas.so.3 PATHS ${FULCRUM_LIBDIR}/blas NO_DEFAULT_PATH)
find_file(FULCRUM_REFERENCE_LAPACK_SO liblapack.so.3 PATHS ${FULCRUM_LIBDIR}/lapack NO_DEFAULT_PATH)
if(NOT FULCRUM_REFERENCE_BLAS_SO OR NOT FULCRUM_REFERENCE_LAPACK_SO)
  message(FATAL_ERROR "the reference libblas.so.3 or liblapack.so.3 is missing: "
                      "apt-get install libblas3 liblapack3 (scripts/install-deps.sh)")
endif()
set(CMAKE_CXX_STANDARD_LIBRARIES
    "-Wl,--disable-new-dtags -Wl,-rpath,${FULCRUM_LIBDIR}/blas:${FULCRUM_LIBDIR}/lapack -Wl,--push-state,--no-as-needed ${FULCRUM_REFERENCE_BLAS_SO} ${FULCRUM_REFERENCE_LAPACK_SO} -Wl,--pop-state")

add_compile_options(-Wall -Wextra -Wpedantic)
if(FULCRUM_FUZZ)
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined -gline-tables-only -O1)
  add_link_options(-fsanitize=address,undefined)
endif()

add_subdirectory(core)
add_subdirectory(drivers)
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
