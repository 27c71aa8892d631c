# The `fulcrum` command. Its commands are a library (fulcrum_cli) so that a test program can
# run the same `serve` with test-only plants registered (tests/support/test_serve_main.cpp).
add_library(fulcrum_cli STATIC args.cpp metrics_command.cpp output.cpp serve_command.cpp)
target_include_directories(fulcrum_cli PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(fulcrum_cli PUBLIC fulcrum_requests fulcrum_server)
target_compile_definitions(fulcrum_cli PRIVATE FULCRUM_WEB_DIR="${CMAKE_BINARY_DIR}/web")

add_executable(fulcrum main.cpp)
target_link_libraries(fulcrum PRIVATE fulcrum_cli)
set_target_properties(fulcrum PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})

# `fulcrum virtual-device`: the Arduino pendulum's firmware on a pseudo-terminal
# (drivers/virtual).
target_sources(fulcrum_cli PRIVATE virtual_device_command.cpp)
target_link_libraries(fulcrum_cli PUBLIC fulcrum_virtual_device)
# Each command's file names its own Args and parse_args.
set_target_properties(fulcrum_cli PROPERTIES UNITY_BUILD OFF)
