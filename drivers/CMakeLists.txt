# fulcrum::drivers: hardware rigs. The serial frame (drivers/protocol/fulcrum_serial.h) is a
# header-only C target shared by the host driver and the firmware (drivers/arduino/).
add_library(fulcrum_serial_protocol INTERFACE)
target_include_directories(fulcrum_serial_protocol INTERFACE ${PROJECT_SOURCE_DIR})
