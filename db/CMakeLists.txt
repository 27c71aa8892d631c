# fulcrum::db: the SQLite run store of the lab server; see README.md.
#   sqlite/     fulcrum_sqlite: connection, statements, transactions, errors, migrations
#   fulcrum_db: the file lock, the sample blob codec and the run repository on top of it
#               (its identifications and rig latches in files of their own)
add_subdirectory(sqlite)
add_library(fulcrum_db run_store.cpp identification_rows.cpp rig_latch_rows.cpp file_lock.cpp sample_blob.cpp)
target_include_directories(fulcrum_db PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(fulcrum_db PUBLIC fulcrum_sqlite nlohmann_json::nlohmann_json PRIVATE fulcrum_log)
