// A small RAII wrapper over the SQLite C API: a connection with a cache of
// prepared statements, statements that reset themselves, transactions that
// roll back unless committed. Internal to storage/.
#pragma once

#include <sqlite3.h>

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <unordered_map>

#include "core/common/expected.hpp"

namespace knitd::storage::sql {

// "what: sqlite message" with the database path as the error's file.
Error db_error(sqlite3* db, std::string_view what, const std::string& path);

class Conn;

// A prepared statement borrowed from the connection's cache; reset and
// unbound when it goes out of scope.
class Stmt {
 public:
  Stmt(Conn* conn, sqlite3_stmt* s) : conn_(conn), s_(s) {}
  Stmt(Stmt&& o) noexcept : conn_(o.conn_), s_(o.s_) { o.s_ = nullptr; }
  Stmt(const Stmt&) = delete;
  Stmt& operator=(const Stmt&) = delete;
  Stmt& operator=(Stmt&&) = delete;
  ~Stmt();

  Stmt& bind(int i, std::int64_t v);
  Stmt& bind(int i, int v) { return bind(i, static_cast<std::int64_t>(v)); }
  Stmt& bind(int i, double v);
  Stmt& bind(int i, std::string_view v);  // copied (SQLITE_TRANSIENT)
  Stmt& bind(int i, const char* v) { return bind(i, std::string_view(v)); }
  Stmt& bind(int i, const std::string& v) { return bind(i, std::string_view(v)); }
  Stmt& bind_null(int i);
  // Binds a named parameter (":who") if the statement has it; else nothing.
  Stmt& bind_named(const char* name, std::int64_t v);
  template <class T>
  Stmt& bind(int i, const std::optional<T>& v) { return v ? bind(i, *v) : bind_null(i); }

  // true: a row is available; false: done.
  Expected<bool> step();
  // Steps to completion, expecting no row.
  Expected<bool> exec();

  std::int64_t i64(int col) const { return sqlite3_column_int64(s_, col); }
  int i32(int col) const { return sqlite3_column_int(s_, col); }
  double f64(int col) const { return sqlite3_column_double(s_, col); }
  bool is_null(int col) const { return sqlite3_column_type(s_, col) == SQLITE_NULL; }
  std::string text(int col) const;

 private:
  Conn* conn_;
  sqlite3_stmt* s_;
};

class Conn {
 public:
  // Opens (or creates) the file. Does not yet touch its contents.
  static Expected<std::unique_ptr<Conn>> open(const std::string& path, int busy_timeout_ms);
  ~Conn();
  Conn(const Conn&) = delete;
  Conn& operator=(const Conn&) = delete;

  sqlite3* raw() const { return db_; }
  const std::string& path() const { return path_; }

  // A cached prepared statement for this SQL text.
  Expected<Stmt> prepare(std::string_view sql);
  // Runs one or more statements without results.
  Expected<bool> exec(std::string_view sql);
  // A single integer from a query ("PRAGMA user_version").
  Expected<std::int64_t> query_int(std::string_view sql);

  Error error(std::string_view what) const { return db_error(db_, what, path_); }

 private:
  Conn(sqlite3* db, std::string path) : db_(db), path_(std::move(path)) {}
  sqlite3* db_;
  std::string path_;
  std::unordered_map<std::string, sqlite3_stmt*> cache_;
};

// BEGIN IMMEDIATE (write) or BEGIN (read); rolls back on destruction unless
// commit() succeeded.
class Tx {
 public:
  static Expected<Tx> begin(Conn& c, bool write);
  Tx(Tx&& o) noexcept : c_(o.c_), open_(o.open_) { o.open_ = false; }
  Tx(const Tx&) = delete;
  Tx& operator=(const Tx&) = delete;
  Tx& operator=(Tx&&) = delete;
  ~Tx();
  Expected<bool> commit();

 private:
  explicit Tx(Conn& c) : c_(&c), open_(true) {}
  Conn* c_;
  bool open_;
};

}  // namespace knitd::storage::sql
