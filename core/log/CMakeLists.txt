# fulcrum::log: the product's one logger (stderr, one line per message); see README.md.
# Depends on nothing of Fulcrum's, so any target may link it; core's numerics do not.
find_package(Threads REQUIRED)
add_library(fulcrum_log logger.cpp)
target_include_directories(fulcrum_log PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(fulcrum_log PUBLIC Threads::Threads)
