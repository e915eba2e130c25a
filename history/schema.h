// The fleet history's schema and queries, the same text for SQLite and
// PostgreSQL (docs/fleet.md). `?` marks a bound parameter; the PostgreSQL
// backend numbers them ($1, $2, ...). No value is ever written into the SQL.
#pragma once

namespace circdiag::history::sql {

constexpr int kSchemaVersion = 1;

// One statement per entry (PostgreSQL's prepared statements take one).
constexpr const char* kSchema[] = {
    "CREATE TABLE IF NOT EXISTS results ("
    " id TEXT PRIMARY KEY,"                 // SHA-256 of the JSON
    " machine TEXT NOT NULL,"
    " time_utc TEXT NOT NULL,"              // ISO 8601 UTC
    " time_s DOUBLE PRECISION NOT NULL,"    // Unix seconds
    " plane TEXT NOT NULL,"
    " source TEXT NOT NULL,"
    " verdict_ok INTEGER NOT NULL,"
    " reasons TEXT NOT NULL,"
    " json TEXT NOT NULL)",
    "CREATE INDEX IF NOT EXISTS results_by_machine_time ON results (machine, time_s)",
    "CREATE TABLE IF NOT EXISTS effect_values ("
    " result_id TEXT NOT NULL REFERENCES results (id),"
    " machine TEXT NOT NULL,"
    " time_s DOUBLE PRECISION NOT NULL,"
    " effect TEXT NOT NULL,"
    " param TEXT NOT NULL,"
    " param_rank INTEGER NOT NULL,"         // 0: the effect's first parameter
    " value DOUBLE PRECISION NOT NULL,"
    " PRIMARY KEY (result_id, effect, param))",
    // Covering (value included): the fleet query reads the index alone.
    "CREATE INDEX IF NOT EXISTS effect_values_series ON effect_values (effect, param_rank, machine, time_s, value)",
    "CREATE INDEX IF NOT EXISTS effect_values_by_param ON effect_values (machine, effect, param, time_s)",
    "CREATE TABLE IF NOT EXISTS schema_version (version INTEGER NOT NULL)",
};

constexpr const char* kSchemaVersionGet = "SELECT version FROM schema_version";
constexpr const char* kSchemaVersionSet = "INSERT INTO schema_version (version) VALUES (?)";

constexpr const char* kInsertResult =
    "INSERT INTO results (id, machine, time_utc, time_s, plane, source, verdict_ok, reasons, json)"
    " VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?) ON CONFLICT (id) DO NOTHING";
constexpr const char* kInsertValue =
    "INSERT INTO effect_values (result_id, machine, time_s, effect, param, param_rank, value)"
    " VALUES (?, ?, ?, ?, ?, ?, ?) ON CONFLICT (result_id, effect, param) DO NOTHING";

// list: machine ("" = all), since, limit (-1 = all)
constexpr const char* kList =
    "SELECT id, machine, time_utc, time_s, plane, source, verdict_ok, reasons FROM results"
    " WHERE (? = '' OR machine = ?) AND time_s >= ? ORDER BY time_s, id LIMIT ?";

// The first parameter's name of an effect of a machine.
constexpr const char* kFirstParam =
    "SELECT param FROM effect_values WHERE machine = ? AND effect = ? AND param_rank = 0 LIMIT 1";
constexpr const char* kSeries =
    "SELECT time_s, value FROM effect_values WHERE machine = ? AND effect = ? AND param = ? ORDER BY time_s";

constexpr const char* kLatestPerMachine =
    "SELECT r.id, r.machine, r.time_utc, r.time_s, r.plane, r.source, r.verdict_ok, r.reasons FROM results r"
    " JOIN (SELECT machine, MAX(time_s) AS t FROM results GROUP BY machine) m"
    " ON r.machine = m.machine AND r.time_s = m.t ORDER BY r.machine, r.id";

// The first parameter of one effect for every machine.
constexpr const char* kFirstParams =
    "SELECT machine, time_s, value FROM effect_values WHERE effect = ? AND param_rank = 0"
    " ORDER BY machine, time_s";

constexpr const char* kJsonOf = "SELECT json FROM results WHERE id = ?";

}  // namespace circdiag::history::sql
