find_package(benchmark REQUIRED)
file(GLOB FULCRUM_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_bench.cpp)
list(REMOVE_ITEM FULCRUM_BENCH_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/server_bench.cpp
     ${CMAKE_CURRENT_SOURCE_DIR}/identify_bench.cpp)
if(FULCRUM_BENCH_SOURCES)
  add_executable(core_bench ${FULCRUM_BENCH_SOURCES})
  # runtime_bench runs whole requests (prepare_run, summarize) on the tree's examples/.
  target_link_libraries(core_bench PRIVATE fulcrum_requests benchmark::benchmark benchmark::benchmark_main)
  target_compile_definitions(core_bench PRIVATE FULCRUM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endif()

# The server under load: its own program, it takes about a minute.
add_executable(server_bench server_bench.cpp)
target_link_libraries(server_bench PRIVATE fulcrum_server benchmark::benchmark benchmark::benchmark_main)

# Grey-box identification: a few seconds a fit, so its own program. Its data are the tests'
# synthetic QUBE (tests/support/synthetic_qube.hpp).
add_executable(identify_bench identify_bench.cpp)
target_link_libraries(identify_bench PRIVATE fulcrum_identify benchmark::benchmark benchmark::benchmark_main)
target_include_directories(identify_bench PRIVATE ${PROJECT_SOURCE_DIR}/tests)

# The serial round trip at 1 kHz over a pty with the virtual device (drivers/virtual) and, when
# the tests built it (gcc-avr, libsimavr), with the firmware on simavr (fulcrum_simavr_rig, run
# as a child process: the GPL harness is never linked in): real time, about 40 s, so its own
# program and not part of core_bench's glob.
if(TARGET core_bench)
  get_target_property(FULCRUM_CORE_BENCH_SOURCES core_bench SOURCES)
  list(REMOVE_ITEM FULCRUM_CORE_BENCH_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/serial_bench.cpp)
  set_property(TARGET core_bench PROPERTY SOURCES ${FULCRUM_CORE_BENCH_SOURCES})
endif()
add_executable(serial_bench serial_bench.cpp)
target_link_libraries(serial_bench PRIVATE fulcrum_virtual_device nlohmann_json::nlohmann_json benchmark::benchmark
                      benchmark::benchmark_main)
if(TARGET fulcrum_simavr_rig)
  target_compile_definitions(serial_bench PRIVATE FULCRUM_SIMAVR_RIG="$<TARGET_FILE:fulcrum_simavr_rig>"
                             FULCRUM_FIRMWARE_ELF="${FULCRUM_FIRMWARE_ELF}")
  add_dependencies(serial_bench fulcrum_simavr_rig fulcrum_firmware)
  # It starts the harness as the simavr tests do (tests/support/spawn_child.hpp).
  target_include_directories(serial_bench PRIVATE ${PROJECT_SOURCE_DIR}/tests)
endif()
