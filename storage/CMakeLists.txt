# knitd_storage: the persistent state (SQLite in WAL mode) behind storage.hpp.
# Depends on SQLite, OpenSSL's libcrypto (SHA-256, random keys) and, from
# knitd_core, only common/expected.
find_package(SQLite3 REQUIRED)
find_package(OpenSSL REQUIRED COMPONENTS Crypto)

add_library(knitd_storage STATIC
  blob_files.cpp
  hash.cpp
  schema.cpp
  sqlite.cpp
  sqlite_store.cpp
  state.cpp)
target_include_directories(knitd_storage PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(knitd_storage PUBLIC knitd_core PRIVATE SQLite::SQLite3 OpenSSL::Crypto)
