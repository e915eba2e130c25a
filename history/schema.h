// The fleet history's schema and queries, the same text for SQLite and
// PostgreSQL (docs/fleet.md). `?` marks a bound parameter; the PostgreSQL
// backend numbers them ($1, $2, ...). No value is ever written into the SQL.
#pragma once
#include <cstddef>

namespace circdiag::history::sql {

constexpr int kSchemaVersion = 3;  // 2: the machines and series summaries; 3: series results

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
    " json TEXT NOT NULL,"
    " kind TEXT NOT NULL DEFAULT 'test')",  // 'test' or 'series' (version 3)
    "CREATE INDEX IF NOT EXISTS results_by_machine_time ON results (machine, time_s)",
    "CREATE TABLE IF NOT EXISTS effect_values ("
    " result_id TEXT NOT NULL REFERENCES results (id),"
    " machine TEXT NOT NULL,"
    " time_s DOUBLE PRECISION NOT NULL,"
    " effect TEXT NOT NULL,"
    " param TEXT NOT NULL,"
    " param_rank INTEGER NOT NULL,"         // 0: the effect's first parameter
    " value DOUBLE PRECISION NOT NULL,"
    // A test's own value that a series' joint value supersedes: the series'
    // id ('' for a point of the trends; version 3, docs/fleet.md "Series").
    " superseded_by TEXT NOT NULL DEFAULT '',"
    " PRIMARY KEY (result_id, effect, param))",
    // Covering (value included): the fleet query reads the index alone.
    "CREATE INDEX IF NOT EXISTS effect_values_series ON effect_values (effect, param_rank, machine, time_s, value)",
    "CREATE INDEX IF NOT EXISTS effect_values_by_param ON effect_values (machine, effect, param, time_s)",
    // The fleet's summaries, kept up to date at ingest (kUpsert*), so that
    // `history fleet` reads one row per machine and per series instead of
    // every result. machines: each machine's latest result.
    "CREATE TABLE IF NOT EXISTS machines ("
    " machine TEXT PRIMARY KEY,"
    " result_id TEXT NOT NULL,"
    " time_utc TEXT NOT NULL,"
    " time_s DOUBLE PRECISION NOT NULL,"
    " plane TEXT NOT NULL,"
    " source TEXT NOT NULL,"
    " verdict_ok INTEGER NOT NULL,"
    " reasons TEXT NOT NULL)",
    // series: each machine's effect (its first parameter, the one EFFECT_MAX
    // limits): point count, latest value, and the robust line fitted over
    // fit_points of them (fit_points <> points: to be refitted).
    "CREATE TABLE IF NOT EXISTS series ("
    " machine TEXT NOT NULL,"
    " effect TEXT NOT NULL,"
    " points INTEGER NOT NULL,"
    " last_time_s DOUBLE PRECISION NOT NULL,"
    " last_value DOUBLE PRECISION NOT NULL,"
    " fit_points INTEGER NOT NULL DEFAULT 0,"
    " fitted INTEGER NOT NULL DEFAULT 0,"
    " significant INTEGER NOT NULL DEFAULT 0,"
    " t0_s DOUBLE PRECISION NOT NULL DEFAULT 0,"
    " level DOUBLE PRECISION NOT NULL DEFAULT 0,"
    " level_u DOUBLE PRECISION NOT NULL DEFAULT 0,"
    " slope_per_day DOUBLE PRECISION NOT NULL DEFAULT 0,"
    " slope_u DOUBLE PRECISION NOT NULL DEFAULT 0,"
    " cov_level_slope DOUBLE PRECISION NOT NULL DEFAULT 0,"
    " fit_last_s DOUBLE PRECISION NOT NULL DEFAULT 0,"
    " PRIMARY KEY (machine, effect))",
    // A series result's tests (version 3): how each is found among the
    // single results (by the id the series names, else by machine, time and
    // plane), and the library effects fitted jointly with it (space-separated).
    "CREATE TABLE IF NOT EXISTS series_members ("
    " series_id TEXT NOT NULL REFERENCES results (id),"
    " test_index INTEGER NOT NULL,"
    " label TEXT NOT NULL,"
    " plane TEXT NOT NULL,"
    " machine TEXT NOT NULL,"
    " has_time INTEGER NOT NULL,"
    " time_s DOUBLE PRECISION NOT NULL,"
    " result_id TEXT NOT NULL,"
    " joint_effects TEXT NOT NULL,"
    " PRIMARY KEY (series_id, test_index))",
    "CREATE INDEX IF NOT EXISTS series_members_by_machine ON series_members (machine, time_s)",
    // The single results found for a series' tests.
    "CREATE TABLE IF NOT EXISTS series_member_results ("
    " series_id TEXT NOT NULL REFERENCES results (id),"
    " test_index INTEGER NOT NULL,"
    " result_id TEXT NOT NULL REFERENCES results (id),"
    " PRIMARY KEY (series_id, test_index, result_id))",
    "CREATE INDEX IF NOT EXISTS series_member_results_by_result ON series_member_results (result_id)",
    "CREATE TABLE IF NOT EXISTS schema_version (version INTEGER NOT NULL)",
};

// Version 1 had no summaries: filled once from the results (create_schema).
constexpr const char* kMigrateTo2[] = {
    "INSERT INTO machines (machine, result_id, time_utc, time_s, plane, source, verdict_ok, reasons)"
    " SELECT machine, id, time_utc, time_s, plane, source, verdict_ok, reasons FROM results r"
    " WHERE NOT EXISTS (SELECT 1 FROM results n WHERE n.machine = r.machine"
    " AND (n.time_s > r.time_s OR (n.time_s = r.time_s AND n.id < r.id)))",
    "INSERT INTO series (machine, effect, points, last_time_s, last_value)"
    " SELECT machine, effect, COUNT(*), MAX(time_s), 0 FROM effect_values WHERE param_rank = 0"
    " GROUP BY machine, effect",
    "UPDATE series SET last_value = (SELECT v.value FROM effect_values v WHERE v.machine = series.machine"
    " AND v.effect = series.effect AND v.param_rank = 0 ORDER BY v.time_s DESC, v.value DESC LIMIT 1)",
};
// Version 2 had single results only: the series' columns, with their defaults
// (every stored result a test, every value a point of the trends).
constexpr const char* kMigrateTo3[] = {
    "ALTER TABLE results ADD COLUMN kind TEXT NOT NULL DEFAULT 'test'",
    "ALTER TABLE effect_values ADD COLUMN superseded_by TEXT NOT NULL DEFAULT ''",
};
// Each first in its migration's transaction: no row changed, another process migrated.
constexpr const char* kClaimMigrationTo2 = "UPDATE schema_version SET version = 2 WHERE version = 1";
constexpr const char* kClaimMigrationTo3 = "UPDATE schema_version SET version = 3 WHERE version = 2";

constexpr const char* kSchemaVersionGet = "SELECT version FROM schema_version";
constexpr const char* kSchemaVersionSet = "INSERT INTO schema_version (version) VALUES (?)";

// Ingest: each statement takes many rows (`head` + `row`, `row`, ... +
// `tail`, up to kRowsPerStatement rows), a batch of results in a few
// statements instead of a dozen per result (docs/fleet.md, "Scale").
constexpr std::size_t kRowsPerStatement = 100;
struct RowsStatement {
  const char* head;
  const char* row;
  const char* tail;
};
// The new results' ids come back (a result stored before: no row).
constexpr RowsStatement kInsertResults = {
    "INSERT INTO results (id, machine, time_utc, time_s, plane, source, verdict_ok, reasons, json, kind) VALUES ",
    "(?, ?, ?, ?, ?, ?, ?, ?, ?, ?)", " ON CONFLICT (id) DO NOTHING RETURNING id"};
constexpr RowsStatement kInsertValues = {
    "INSERT INTO effect_values (result_id, machine, time_s, effect, param, param_rank, value) VALUES ",
    "(?, ?, ?, ?, ?, ?, ?)", " ON CONFLICT (result_id, effect, param) DO NOTHING"};
// The latest result of each machine of a batch: a later one than the
// stored (ties: the smaller id) replaces it. One row per machine.
constexpr RowsStatement kUpsertMachines = {
    "INSERT INTO machines (machine, result_id, time_utc, time_s, plane, source, verdict_ok, reasons) VALUES ",
    "(?, ?, ?, ?, ?, ?, ?, ?)",
    " ON CONFLICT (machine) DO UPDATE SET"
    " result_id = excluded.result_id, time_utc = excluded.time_utc, time_s = excluded.time_s,"
    " plane = excluded.plane, source = excluded.source, verdict_ok = excluded.verdict_ok, reasons = excluded.reasons"
    " WHERE excluded.time_s > machines.time_s"
    " OR (excluded.time_s = machines.time_s AND excluded.result_id < machines.result_id)"};
// A batch's points of each series (machine, effect, count, latest time_s and
// its value); the latest value kept (ties in time: the larger value, as the
// series' order has it). One row per series.
constexpr RowsStatement kUpsertSeries = {
    "INSERT INTO series (machine, effect, points, last_time_s, last_value) VALUES ", "(?, ?, ?, ?, ?)",
    " ON CONFLICT (machine, effect) DO UPDATE SET points = series.points + excluded.points,"
    " last_value = CASE WHEN excluded.last_time_s > series.last_time_s OR (excluded.last_time_s = series.last_time_s"
    " AND excluded.last_value > series.last_value) THEN excluded.last_value ELSE series.last_value END,"
    " last_time_s = CASE WHEN excluded.last_time_s > series.last_time_s THEN excluded.last_time_s"
    " ELSE series.last_time_s END"};
// Series results (docs/fleet.md, "Series"): their tests, the single
// results that are those tests, and the test's values their joint values supersede.
constexpr RowsStatement kInsertSeriesMembers = {
    "INSERT INTO series_members (series_id, test_index, label, plane, machine, has_time, time_s, result_id,"
    " joint_effects) VALUES ",
    "(?, ?, ?, ?, ?, ?, ?, ?, ?)", " ON CONFLICT (series_id, test_index) DO NOTHING"};
// The tests of the series of some machines (a batch's new single results may be some).
constexpr RowsStatement kSeriesMembersOf = {
    "SELECT series_id, test_index, machine, has_time, time_s, plane, result_id, joint_effects FROM series_members"
    " WHERE machine IN (",
    "?", ")"};
constexpr const char* kTestResultById = "SELECT id, machine FROM results WHERE id = ? AND kind = 'test'";
constexpr const char* kTestResultsOf =
    "SELECT id, machine FROM results WHERE machine = ? AND time_s = ? AND plane = ? AND kind = 'test'";
constexpr RowsStatement kInsertMemberResults = {
    "INSERT INTO series_member_results (series_id, test_index, result_id) VALUES ", "(?, ?, ?)",
    " ON CONFLICT (series_id, test_index, result_id) DO NOTHING"};
// series id, the test's result id, then its jointly fitted effects (one `?` each).
constexpr RowsStatement kSupersede = {
    "UPDATE effect_values SET superseded_by = ? WHERE result_id = ? AND superseded_by = '' AND effect IN (", "?",
    ")"};
// A series whose points changed otherwise than by new ones: counted again,
// its latest value read again, and refitted (fit_points -1).
constexpr const char* kRecountSeries =
    "UPDATE series SET"
    " points = (SELECT COUNT(*) FROM effect_values v WHERE v.machine = series.machine AND v.effect = series.effect"
    " AND v.param_rank = 0 AND v.superseded_by = ''),"
    " last_time_s = COALESCE((SELECT MAX(v.time_s) FROM effect_values v WHERE v.machine = series.machine"
    " AND v.effect = series.effect AND v.param_rank = 0 AND v.superseded_by = ''), 0),"
    " last_value = COALESCE((SELECT v.value FROM effect_values v WHERE v.machine = series.machine"
    " AND v.effect = series.effect AND v.param_rank = 0 AND v.superseded_by = ''"
    " ORDER BY v.time_s DESC, v.value DESC LIMIT 1), 0),"
    " fit_points = -1 WHERE machine = ? AND effect = ?";
constexpr const char* kStaleSeries = "SELECT machine, effect FROM series WHERE fit_points <> points";
// The first parameter of one effect of one machine, in the series' order.
constexpr const char* kFirstParamSeries =
    "SELECT time_s, value FROM effect_values WHERE machine = ? AND effect = ? AND param_rank = 0"
    " AND superseded_by = '' ORDER BY time_s, value";
constexpr const char* kStoreFit =
    "UPDATE series SET fit_points = ?, fitted = ?, significant = ?, t0_s = ?, level = ?, level_u = ?,"
    " slope_per_day = ?, slope_u = ?, cov_level_slope = ?, fit_last_s = ? WHERE machine = ? AND effect = ?";
constexpr const char* kMachines =
    "SELECT result_id, machine, time_utc, time_s, plane, source, verdict_ok, reasons FROM machines ORDER BY machine";
constexpr const char* kSeriesSummaries =
    "SELECT machine, effect, points, last_time_s, last_value, fit_points, fitted, significant, t0_s, level, level_u,"
    " slope_per_day, slope_u, cov_level_slope, fit_last_s FROM series ORDER BY machine, effect";

// list: machine ("" = all), since, limit (-1 = all); a series' test count,
// the series a test belongs to ('': none; two: the smaller id).
constexpr const char* kList =
    "SELECT id, machine, time_utc, time_s, plane, source, verdict_ok, reasons, kind,"
    " (SELECT COUNT(*) FROM series_members m WHERE m.series_id = results.id),"
    " COALESCE((SELECT MIN(l.series_id) FROM series_member_results l WHERE l.result_id = results.id), '')"
    " FROM results WHERE (? = '' OR machine = ?) AND time_s >= ? ORDER BY time_s, id LIMIT ?";

// The first parameter's name of an effect of a machine.
constexpr const char* kFirstParam =
    "SELECT param FROM effect_values WHERE machine = ? AND effect = ? AND param_rank = 0 AND superseded_by = ''"
    " LIMIT 1";
constexpr const char* kSeries =
    "SELECT time_s, value FROM effect_values WHERE machine = ? AND effect = ? AND param = ? AND superseded_by = ''"
    " ORDER BY time_s, value";

constexpr const char* kJsonOf = "SELECT json FROM results WHERE id = ?";

}  // namespace circdiag::history::sql
