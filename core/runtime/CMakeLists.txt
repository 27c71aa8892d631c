# fulcrum::core runtime; see README.md.
find_package(Threads REQUIRED)
file(GLOB FULCRUM_RUNTIME_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(fulcrum_runtime ${FULCRUM_RUNTIME_SOURCES})
target_link_libraries(fulcrum_runtime PUBLIC fulcrum_plants Threads::Threads)
