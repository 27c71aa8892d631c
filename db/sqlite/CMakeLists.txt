# fulcrum_sqlite (namespace fulcrum::db): the RAII layer over SQLite's C API that the run
# store is built on; see README.md. Nothing here knows about runs.
find_package(SQLite3 REQUIRED)
add_library(fulcrum_sqlite error.cpp database.cpp statement.cpp transaction.cpp migrate.cpp)
target_include_directories(fulcrum_sqlite PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(fulcrum_sqlite PUBLIC nlohmann_json::nlohmann_json PRIVATE SQLite::SQLite3 fulcrum_log)
