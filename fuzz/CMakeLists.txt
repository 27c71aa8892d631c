# The fuzz target compiles the request parsers and the core with clang's libFuzzer and
# AddressSanitizer; it is its own build (scripts/fuzz.sh), since the flags apply to all code.
add_executable(requests_fuzz requests_fuzz.cpp)
target_link_libraries(requests_fuzz PRIVATE fulcrum_requests)
target_compile_options(requests_fuzz PRIVATE -fsanitize=fuzzer)
target_link_options(requests_fuzz PRIVATE -fsanitize=fuzzer)

# The serial frame decoder of the microcontroller rigs (drivers/protocol), header-only C.
add_executable(serial_frame_fuzz serial_frame_fuzz.cpp)
target_link_libraries(serial_frame_fuzz PRIVATE fulcrum_serial_protocol)
target_compile_options(serial_frame_fuzz PRIVATE -fsanitize=fuzzer)
target_link_options(serial_frame_fuzz PRIVATE -fsanitize=fuzzer)

# The firmware's receive path and tick (drivers/arduino/firmware_core), C.
add_executable(firmware_fuzz firmware_fuzz.cpp)
target_link_libraries(firmware_fuzz PRIVATE fulcrum_firmware_core)
target_compile_options(firmware_fuzz PRIVATE -fsanitize=fuzzer)
target_link_options(firmware_fuzz PRIVATE -fsanitize=fuzzer)
