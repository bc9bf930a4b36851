// The SQLite schema as an ordered list of migrations. Version N of the
// schema is migrations()[0..N-1] applied in order; PRAGMA user_version holds
// N. Each step runs in its own transaction together with the version bump.
// Steps are never edited once released: changes are new steps at the end.
#pragma once

#include <span>
#include <string_view>

namespace knitd::storage {

struct Migration {
  int version;           // the schema version after this step
  std::string_view what; // one line: what it adds
  std::string_view sql;  // one or more statements
};

std::span<const Migration> migrations();

// PRAGMA application_id of knitd databases ('knit').
inline constexpr int kApplicationId = 0x6b6e6974;

}  // namespace knitd::storage
