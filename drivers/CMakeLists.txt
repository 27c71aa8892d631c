# fulcrum::drivers: hardware rigs. The serial frame (drivers/protocol/fulcrum_serial.h) is a
# header-only C target shared by the host driver and the firmware (drivers/arduino/).
add_library(fulcrum_serial_protocol INTERFACE)
target_include_directories(fulcrum_serial_protocol INTERFACE ${PROJECT_SOURCE_DIR})

# The serial line (termios raw mode) and the pseudo-terminal the emulated devices sit behind.
# SerialRig: the Arduino pendulum's firmware over that line as a core::Rig.
add_library(fulcrum_drivers serial/serial_port.cpp serial/serial_rig.cpp)
target_include_directories(fulcrum_drivers PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(fulcrum_drivers PUBLIC fulcrum_serial_protocol fulcrum_runtime)

# The Arduino pendulum's firmware logic in portable C (drivers/arduino/firmware_core.h): the
# same source the ATmega2560 build wraps in its timer, SPI and UART code, built here for the
# host (the virtual device, the tests).
add_library(fulcrum_firmware_core STATIC arduino/firmware_core.c)
target_include_directories(fulcrum_firmware_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(fulcrum_firmware_core PUBLIC fulcrum_serial_protocol)
set_target_properties(fulcrum_firmware_core PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON)

# The pendulum's hardware as the firmware sees it (encoder words, PWM to volts) with the furuta
# plant behind it: what the virtual device and the simavr harness put behind their pins.
add_library(fulcrum_emulation STATIC emulation/emulated_pendulum.cpp)
target_include_directories(fulcrum_emulation PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(fulcrum_emulation PUBLIC fulcrum_runtime)

# The pendulum as a device file (drivers/virtual/virtual_device.hpp): the firmware logic with
# its hooks on the emulated pendulum, behind a pseudo-terminal; `fulcrum virtual-device`.
find_package(Threads REQUIRED)
add_library(fulcrum_virtual_device STATIC virtual/virtual_device.cpp)
target_include_directories(fulcrum_virtual_device PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(fulcrum_virtual_device PUBLIC fulcrum_drivers fulcrum_firmware_core fulcrum_emulation Threads::Threads)
