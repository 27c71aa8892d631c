# fulcrum::core control numerics; see README.md.
file(GLOB FULCRUM_CONTROL_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(fulcrum_control ${FULCRUM_CONTROL_SOURCES})
target_include_directories(fulcrum_control PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(fulcrum_control PUBLIC Eigen3::Eigen PRIVATE ${SLICOT_LIBRARY} ${LAPACK_LIBRARIES})
