#include "storage/schema.hpp"

namespace knitd::storage {

namespace {

// Version 1: keys, jobs, events, idempotency keys, blobs and artifacts.
constexpr std::string_view kV1 = R"sql(
CREATE TABLE api_keys (
  id          INTEGER PRIMARY KEY,
  name        TEXT NOT NULL,
  role        TEXT NOT NULL CHECK (role IN ('storefront', 'shop', 'worker', 'admin')),
  secret_hash TEXT NOT NULL UNIQUE,      -- sha256 hex of the secret; the secret itself is never stored
  prefix      TEXT NOT NULL,
  created_at  INTEGER NOT NULL,
  revoked_at  INTEGER
);
CREATE TABLE blobs (
  sha256     TEXT PRIMARY KEY,
  size       INTEGER NOT NULL,
  created_at INTEGER NOT NULL
) WITHOUT ROWID;
CREATE TABLE jobs (
  id              INTEGER PRIMARY KEY AUTOINCREMENT,
  owner           INTEGER NOT NULL,      -- api_keys.id of the storefront, 0 for the service
  state           TEXT NOT NULL,
  mesh_sha256     TEXT NOT NULL REFERENCES blobs(sha256),
  mesh_format     TEXT NOT NULL,
  params          TEXT NOT NULL,
  params_hash     TEXT NOT NULL,
  idempotency_key TEXT NOT NULL DEFAULT '',
  error           TEXT NOT NULL DEFAULT '',
  created_at      INTEGER NOT NULL,
  updated_at      INTEGER NOT NULL
);
CREATE INDEX jobs_owner ON jobs(owner, id);
CREATE INDEX jobs_state ON jobs(state, id);
CREATE TABLE idempotency_keys (
  owner        INTEGER NOT NULL,
  key          TEXT NOT NULL,
  request_hash TEXT NOT NULL,
  job_id       INTEGER NOT NULL REFERENCES jobs(id),
  created_at   INTEGER NOT NULL,
  PRIMARY KEY (owner, key)
) WITHOUT ROWID;
CREATE TABLE events (
  seq      INTEGER PRIMARY KEY AUTOINCREMENT,
  job_id   INTEGER NOT NULL REFERENCES jobs(id),
  at       INTEGER NOT NULL,
  kind     TEXT NOT NULL,
  state    TEXT,
  fraction REAL NOT NULL DEFAULT -1,
  stage    TEXT NOT NULL DEFAULT '',
  message  TEXT NOT NULL DEFAULT ''
);
CREATE INDEX events_job ON events(job_id, seq);
CREATE TABLE artifacts (
  job_id     INTEGER NOT NULL REFERENCES jobs(id),
  name       TEXT NOT NULL,
  machine    TEXT NOT NULL DEFAULT '',
  sha256     TEXT NOT NULL REFERENCES blobs(sha256),
  created_at INTEGER NOT NULL,
  PRIMARY KEY (job_id, name, machine)
) WITHOUT ROWID;
)sql";

// Version 2: the worker and shop side: tasks with leases, machines, claims.
constexpr std::string_view kV2 = R"sql(
ALTER TABLE jobs ADD COLUMN machine TEXT NOT NULL DEFAULT '';
ALTER TABLE jobs ADD COLUMN claimed_by INTEGER NOT NULL DEFAULT 0;
ALTER TABLE jobs ADD COLUMN claim_id INTEGER NOT NULL DEFAULT 0;
CREATE TABLE tasks (
  id             INTEGER PRIMARY KEY AUTOINCREMENT,
  job_id         INTEGER NOT NULL REFERENCES jobs(id),
  kind           TEXT NOT NULL CHECK (kind IN ('design', 'compile', 'preview')),
  machine        TEXT NOT NULL DEFAULT '',
  state          TEXT NOT NULL,
  attempts       INTEGER NOT NULL DEFAULT 0,
  max_attempts   INTEGER NOT NULL,
  worker         TEXT NOT NULL DEFAULT '',
  lease_deadline INTEGER NOT NULL DEFAULT 0,
  last_error     TEXT NOT NULL DEFAULT '',
  created_at     INTEGER NOT NULL,
  updated_at     INTEGER NOT NULL
);
CREATE INDEX tasks_queue ON tasks(state, id);
CREATE INDEX tasks_lease ON tasks(state, lease_deadline);
CREATE INDEX tasks_job ON tasks(job_id);
CREATE TABLE machines (
  id         INTEGER PRIMARY KEY,
  owner      INTEGER NOT NULL REFERENCES api_keys(id),
  name       TEXT NOT NULL,
  profile    TEXT NOT NULL,
  created_at INTEGER NOT NULL,
  UNIQUE (owner, name)
);
CREATE TABLE claims (
  id         INTEGER PRIMARY KEY AUTOINCREMENT,
  job_id     INTEGER NOT NULL REFERENCES jobs(id),
  shop       INTEGER NOT NULL,
  machine_id INTEGER NOT NULL REFERENCES machines(id),
  state      TEXT NOT NULL,
  deadline   INTEGER NOT NULL,
  created_at INTEGER NOT NULL,
  updated_at INTEGER NOT NULL
);
CREATE INDEX claims_active ON claims(state, deadline);
)sql";

// Version 3: result reuse looks jobs up by their inputs.
constexpr std::string_view kV3 = R"sql(
CREATE INDEX jobs_inputs ON jobs(mesh_sha256, params_hash, id);
CREATE INDEX jobs_claimed_by ON jobs(claimed_by, id) WHERE claimed_by != 0;
)sql";

// Version 4: the storefront's order reference on a job.
constexpr std::string_view kV4 = R"sql(
ALTER TABLE jobs ADD COLUMN customer_ref TEXT NOT NULL DEFAULT '';
)sql";

// Version 5: machine profiles defined by shops (JSON, as `--machine FILE`).
constexpr std::string_view kV5 = R"sql(
CREATE TABLE machine_profiles (
  name       TEXT PRIMARY KEY,
  json       TEXT NOT NULL,
  owner      INTEGER NOT NULL,
  created_at INTEGER NOT NULL
);
)sql";

constexpr Migration kMigrations[] = {
    {1, "api keys, jobs, events, idempotency keys, blobs, artifacts", kV1},
    {2, "tasks with leases, machines, shop claims", kV2},
    {3, "indexes for result reuse and shop job lists", kV3},
    {4, "customer reference on jobs", kV4},
    {5, "machine profiles defined by shops", kV5},
};

}  // namespace

std::span<const Migration> migrations() { return kMigrations; }

}  // namespace knitd::storage
