# fulcrum::core metrics; see README.md.
file(GLOB FULCRUM_METRICS_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(fulcrum_metrics ${FULCRUM_METRICS_SOURCES})
target_link_libraries(fulcrum_metrics PUBLIC fulcrum_runtime)
