# fulcrum::core plants; see README.md.
file(GLOB FULCRUM_PLANTS_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(fulcrum_plants ${FULCRUM_PLANTS_SOURCES})
target_link_libraries(fulcrum_plants PUBLIC fulcrum_control)
set_target_properties(fulcrum_plants PROPERTIES UNITY_BUILD OFF)  # each plant file names its own Field table and kFields
