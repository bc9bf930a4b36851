#include "storage/sqlite.hpp"

namespace knitd::storage::sql {

Error db_error(sqlite3* db, std::string_view what, const std::string& path) {
  std::string msg = "storage: " + std::string(what) + ": ";
  if (db) {
    msg += sqlite3_errmsg(db);
    int ext = sqlite3_extended_errcode(db);
    msg += " (sqlite " + std::to_string(ext) + ")";
  } else {
    msg += "out of memory";
  }
  return make_error(ErrorCode::Io, std::move(msg), Where{path});
}

Stmt::~Stmt() {
  if (s_) {
    sqlite3_reset(s_);
    sqlite3_clear_bindings(s_);
  }
}

Stmt& Stmt::bind(int i, std::int64_t v) {
  sqlite3_bind_int64(s_, i, v);
  return *this;
}
Stmt& Stmt::bind(int i, double v) {
  sqlite3_bind_double(s_, i, v);
  return *this;
}
Stmt& Stmt::bind(int i, std::string_view v) {
  sqlite3_bind_text64(s_, i, v.data(), v.size(), SQLITE_TRANSIENT, SQLITE_UTF8);
  return *this;
}
Stmt& Stmt::bind_named(const char* name, std::int64_t v) {
  int i = sqlite3_bind_parameter_index(s_, name);
  if (i > 0) sqlite3_bind_int64(s_, i, v);
  return *this;
}
Stmt& Stmt::bind_null(int i) {
  sqlite3_bind_null(s_, i);
  return *this;
}

Expected<bool> Stmt::step() {
  int rc = sqlite3_step(s_);
  if (rc == SQLITE_ROW) return true;
  if (rc == SQLITE_DONE) return false;
  std::string what = "executing '";
  const char* sql = sqlite3_sql(s_);
  std::string_view sv = sql ? sql : "";
  what += std::string(sv.substr(0, 60));
  if (sv.size() > 60) what += "...";
  what += "'";
  return conn_->error(what);
}

Expected<bool> Stmt::exec() {
  for (;;) {
    auto r = step();
    if (!r) return r.error();
    if (!*r) return true;
  }
}

std::string Stmt::text(int col) const {
  const unsigned char* p = sqlite3_column_text(s_, col);
  int n = sqlite3_column_bytes(s_, col);
  return p ? std::string(reinterpret_cast<const char*>(p), static_cast<std::size_t>(n)) : std::string();
}

Expected<std::unique_ptr<Conn>> Conn::open(const std::string& path, int busy_timeout_ms) {
  sqlite3* db = nullptr;
  int rc = sqlite3_open_v2(path.c_str(), &db,
                           SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_NOMUTEX |
                               SQLITE_OPEN_EXRESCODE,
                           nullptr);
  if (rc != SQLITE_OK) {
    Error e = db_error(db, "opening database", path);
    sqlite3_close_v2(db);
    return e;
  }
  sqlite3_busy_timeout(db, busy_timeout_ms);
  sqlite3_extended_result_codes(db, 1);
  return std::unique_ptr<Conn>(new Conn(db, path));
}

Conn::~Conn() {
  for (auto& [sql, s] : cache_) sqlite3_finalize(s);
  sqlite3_close_v2(db_);
}

Expected<Stmt> Conn::prepare(std::string_view sql) {
  auto it = cache_.find(std::string(sql));
  if (it != cache_.end()) return Stmt(this, it->second);
  sqlite3_stmt* s = nullptr;
  int rc = sqlite3_prepare_v3(db_, sql.data(), static_cast<int>(sql.size()), SQLITE_PREPARE_PERSISTENT,
                              &s, nullptr);
  if (rc != SQLITE_OK) {
    sqlite3_finalize(s);
    return error("preparing '" + std::string(sql.substr(0, 60)) + "'");
  }
  cache_.emplace(std::string(sql), s);
  return Stmt(this, s);
}

Expected<bool> Conn::exec(std::string_view sql) {
  std::string owned(sql);
  char* err = nullptr;
  int rc = sqlite3_exec(db_, owned.c_str(), nullptr, nullptr, &err);
  if (rc != SQLITE_OK) {
    std::string msg = "storage: executing '" + owned.substr(0, 60) + "': " + (err ? err : sqlite3_errstr(rc));
    sqlite3_free(err);
    return make_error(ErrorCode::Io, std::move(msg), Where{path_});
  }
  return true;
}

Expected<std::int64_t> Conn::query_int(std::string_view sql) {
  auto st = prepare(sql);
  if (!st) return st.error();
  auto row = st->step();
  if (!row) return row.error();
  if (!*row) return make_error(ErrorCode::Internal, "storage: no result from '" + std::string(sql) + "'",
                               Where{path_});
  return st->i64(0);
}

Expected<Tx> Tx::begin(Conn& c, bool write) {
  auto r = c.exec(write ? "BEGIN IMMEDIATE" : "BEGIN");
  if (!r) return r.error();
  return Tx(c);
}

Tx::~Tx() {
  if (open_) sqlite3_exec(c_->raw(), "ROLLBACK", nullptr, nullptr, nullptr);
}

Expected<bool> Tx::commit() {
  auto r = c_->exec("COMMIT");
  if (!r) return r.error();  // destructor rolls back
  open_ = false;
  return true;
}

}  // namespace knitd::storage::sql
