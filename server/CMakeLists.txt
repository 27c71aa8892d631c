# fulcrum::server: the lab server (HTTP + WebSocket over Boost.Beast/Asio, header-only
# Boost from libboost-dev). Asio's and Beast's non-template code is compiled once, in
# server.cpp; everything linking fulcrum_server gets the matching definitions.
# Each module is a .hpp/.cpp pair in this folder (globbed, like requests/).
find_package(Boost 1.74 REQUIRED)
find_package(Threads REQUIRED)

file(GLOB FULCRUM_SERVER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(fulcrum_server ${FULCRUM_SERVER_SOURCES})
target_include_directories(fulcrum_server PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(fulcrum_server PUBLIC fulcrum_requests fulcrum_db fulcrum_log Boost::boost Threads::Threads)
target_compile_definitions(fulcrum_server
  PUBLIC BOOST_ASIO_SEPARATE_COMPILATION BOOST_BEAST_SEPARATE_COMPILATION BOOST_ASIO_NO_DEPRECATED
  PRIVATE FULCRUM_VERSION="${PROJECT_VERSION}")
