# fulcrum::requests: JSON requests (design, c2d, ...) shared by the CLI and the server.
file(GLOB FULCRUM_REQUESTS_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(fulcrum_requests ${FULCRUM_REQUESTS_SOURCES})
target_include_directories(fulcrum_requests PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(fulcrum_requests PUBLIC fulcrum_identify fulcrum_metrics fulcrum_drivers nlohmann_json::nlohmann_json)
