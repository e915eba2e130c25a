#include "sql_store.h"

#include <algorithm>
#include <cstdint>
#include <iterator>
#include <map>
#include <set>
#include <tuple>
#include <sstream>

namespace circdiag::history {

namespace {

ResultRecord summary_of(const SqlRow& r) {
  ResultRecord rec;
  rec.id = r.text(0);
  rec.machine = r.text(1);
  rec.time_utc = r.text(2);
  rec.time_s = r.real(3);
  rec.plane = r.text(4);
  rec.source = r.text(5);
  rec.verdict_ok = r.integer(6) != 0;
  rec.reasons = r.text(7);
  return rec;
}

}  // namespace

bool SqlStore::create_schema(std::string& error) {
  for (const char* statement : sql::kSchema)
    if (!exec(statement, error)) return false;
  long long version = -1;
  if (!exec(sql::kSchemaVersionGet, {}, [&](const SqlRow& r) { version = r.integer(0); }, nullptr, error))
    return false;
  if (version < 0)
    return exec(sql::kSchemaVersionSet, {SqlValue::of_int(sql::kSchemaVersion)}, nullptr, nullptr, error);
  // Each older version up one step, each step in one transaction.
  struct Migration {
    long long from;
    const char* claim;
    const char* const* statements;
    std::size_t count;
  };
  const Migration migrations[] = {
      {1, sql::kClaimMigrationTo2, sql::kMigrateTo2, std::size(sql::kMigrateTo2)},  // the summaries from the results
      {2, sql::kClaimMigrationTo3, sql::kMigrateTo3, std::size(sql::kMigrateTo3)},  // the series' columns
  };
  for (const Migration& m : migrations) {
    if (version != m.from) continue;
    auto rollback = [&] {
      std::string ignored;
      exec("ROLLBACK", ignored);
      return false;
    };
    long long claimed = 0;
    if (!exec("BEGIN", error)) return false;
    if (!exec(m.claim, {}, nullptr, &claimed, error)) return rollback();
    for (std::size_t i = 0; i < m.count; ++i)
      if (claimed && !exec(m.statements[i], error)) return rollback();
    if (!exec("COMMIT", error)) return false;
    version = m.from + 1;
  }
  if (version > sql::kSchemaVersion) {
    error = "the history database has schema version " + std::to_string(version) + ", newer than this circdiag's " +
            std::to_string(sql::kSchemaVersion);
    return false;
  }
  return true;
}

const char* SqlStore::rows_text(const sql::RowsStatement& statement, std::size_t rows) {
  std::string& text = rows_texts_[{statement.head, rows}];
  if (text.empty()) {
    text = statement.head;
    for (std::size_t i = 0; i < rows; ++i) text += (i ? ", " : "") + std::string(statement.row);
    text += statement.tail;
  }
  return text.c_str();
}

bool SqlStore::exec_rows(const sql::RowsStatement& statement, std::size_t columns,
                         const std::vector<SqlValue>& values, const RowHandler& row, std::string& error) {
  const std::size_t rows = values.size() / columns;
  for (std::size_t first = 0; first < rows; first += sql::kRowsPerStatement) {
    const std::size_t n = std::min(sql::kRowsPerStatement, rows - first);
    const std::vector<SqlValue> piece(values.begin() + static_cast<std::ptrdiff_t>(first * columns),
                                      values.begin() + static_cast<std::ptrdiff_t>((first + n) * columns));
    if (!exec(rows_text(statement, n), piece, row, nullptr, error)) return false;
  }
  return true;
}

bool SqlStore::insert(const std::vector<ResultRecord>& records, std::size_t& added, std::string& error) {
  added = 0;
  // The batch's rows, each result once (a result twice in a batch: the first).
  std::vector<SqlValue> result_rows;
  std::set<std::string> ids;
  for (const ResultRecord& r : records)
    if (ids.insert(r.id).second)
      result_rows.insert(result_rows.end(),
                         {SqlValue::of(r.id), SqlValue::of(r.machine), SqlValue::of(r.time_utc), SqlValue::of(r.time_s),
                          SqlValue::of(r.plane), SqlValue::of(r.source), SqlValue::of_int(r.verdict_ok ? 1 : 0),
                          SqlValue::of(r.reasons), SqlValue::of(r.json), SqlValue::of(r.kind)});
  if (!exec("BEGIN", error)) return false;
  auto fail = [&](const std::string& e) {
    std::string ignored;
    exec("ROLLBACK", ignored);
    error = e;
    added = 0;
    return false;
  };
  std::set<std::string> fresh;  // the results not stored before
  std::string e;
  if (!exec_rows(sql::kInsertResults, 10, result_rows, [&](const SqlRow& row) { fresh.insert(row.text(0)); }, e))
    return fail(e);
  // Their values, each machine's latest result and each series' new points.
  std::vector<SqlValue> value_rows;
  std::map<std::string, const ResultRecord*> latest;  // by machine
  struct Points {
    long long count = 0;
    double last_time_s = 0, last_value = 0;
  };
  std::map<std::pair<std::string, std::string>, Points> series;  // by (machine, effect)
  std::vector<const ResultRecord*> stored;  // the new ones
  for (const ResultRecord& r : records) {
    if (!fresh.erase(r.id)) continue;  // stored before, or a second copy in this batch
    ++added;
    stored.push_back(&r);
    const ResultRecord*& l = latest[r.machine];
    if (!l || r.time_s > l->time_s || (r.time_s == l->time_s && r.id < l->id)) l = &r;
    std::set<std::pair<std::string, std::string>> params;  // a parameter twice in a result: the first
    for (const EffectValue& v : r.values) {
      if (!params.insert({v.effect, v.param}).second) continue;
      value_rows.insert(value_rows.end(),
                        {SqlValue::of(r.id), SqlValue::of(r.machine), SqlValue::of(r.time_s), SqlValue::of(v.effect),
                         SqlValue::of(v.param), SqlValue::of_int(v.rank), SqlValue::of(v.value)});
      if (v.rank != 0) continue;
      Points& p = series[{r.machine, v.effect}];
      if (p.count == 0 || r.time_s > p.last_time_s || (r.time_s == p.last_time_s && v.value > p.last_value)) {
        p.last_time_s = r.time_s;
        p.last_value = v.value;
      }
      ++p.count;
    }
  }
  std::vector<SqlValue> machine_rows, series_rows;
  for (const auto& [machine, r] : latest)
    machine_rows.insert(machine_rows.end(),
                        {SqlValue::of(machine), SqlValue::of(r->id), SqlValue::of(r->time_utc),
                         SqlValue::of(r->time_s), SqlValue::of(r->plane), SqlValue::of(r->source),
                         SqlValue::of_int(r->verdict_ok ? 1 : 0), SqlValue::of(r->reasons)});
  for (const auto& [key, p] : series)
    series_rows.insert(series_rows.end(), {SqlValue::of(key.first), SqlValue::of(key.second), SqlValue::of_int(p.count),
                                           SqlValue::of(p.last_time_s), SqlValue::of(p.last_value)});
  if (!exec_rows(sql::kInsertValues, 7, value_rows, nullptr, e) ||
      !exec_rows(sql::kUpsertMachines, 8, machine_rows, nullptr, e) ||
      !exec_rows(sql::kUpsertSeries, 5, series_rows, nullptr, e) || !link_series(stored, e))
    return fail(e);
  if (!exec("COMMIT", error)) return fail(error);
  return true;
}

namespace {

std::string joined_words(const std::vector<std::string>& words) {
  std::string out;
  for (const std::string& w : words) out += (out.empty() ? "" : " ") + w;
  return out;
}

std::vector<std::string> split_words(const std::string& text) {
  std::istringstream in(text);
  std::vector<std::string> out;
  for (std::string w; in >> w;) out.push_back(w);
  return out;
}

}  // namespace

bool SqlStore::link_series(const std::vector<const ResultRecord*>& fresh, std::string& error) {
  // A series' test as stored in series_members.
  struct Member {
    std::string series_id, machine, plane, result_id;
    long long index = 0;
    bool has_time = false;
    double time_s = 0;
    std::vector<std::string> joint_effects;
  };
  std::vector<SqlValue> member_rows;
  std::vector<Member> new_members;
  std::set<std::string> machines;  // of the new single results
  for (const ResultRecord* r : fresh) {
    if (r->kind != "series") {
      machines.insert(r->machine);
      continue;
    }
    for (const SeriesMember& m : r->members) {
      member_rows.insert(member_rows.end(),
                         {SqlValue::of(r->id), SqlValue::of_int(m.index), SqlValue::of(m.label), SqlValue::of(m.plane),
                          SqlValue::of(m.machine), SqlValue::of_int(m.has_time ? 1 : 0), SqlValue::of(m.time_s),
                          SqlValue::of(m.result_id), SqlValue::of(joined_words(m.joint_effects))});
      new_members.push_back({r->id, m.machine, m.plane, m.result_id, m.index, m.has_time, m.time_s, m.joint_effects});
    }
  }
  if (new_members.empty() && machines.empty()) return true;
  if (!exec_rows(sql::kInsertSeriesMembers, 9, member_rows, nullptr, error)) return false;
  // The links: (series, test index, result) -> the result's machine and the effects superseded.
  struct Link {
    std::string machine;
    const std::vector<std::string>* effects;
  };
  std::map<std::tuple<std::string, long long, std::string>, Link> links;
  // A new series' tests among every stored single result (this batch's too).
  for (const Member& m : new_members) {
    auto found = [&](const SqlRow& row) { links.insert({{m.series_id, m.index, row.text(0)}, {row.text(1), &m.joint_effects}}); };
    if (!m.result_id.empty()) {
      if (!exec(sql::kTestResultById, {SqlValue::of(m.result_id)}, found, nullptr, error)) return false;
    } else if (m.has_time &&
               !exec(sql::kTestResultsOf, {SqlValue::of(m.machine), SqlValue::of(m.time_s), SqlValue::of(m.plane)},
                     found, nullptr, error)) {
      return false;
    }
  }
  // The new single results among the tests of every stored series (the new ones' too: the links dedupe).
  std::vector<Member> old_members;
  std::vector<SqlValue> machine_values;
  for (const std::string& machine : machines) machine_values.push_back(SqlValue::of(machine));
  if (!exec_rows(sql::kSeriesMembersOf, 1, machine_values, [&](const SqlRow& row) {
        old_members.push_back({row.text(0), row.text(2), row.text(5), row.text(6), row.integer(1),
                               row.integer(3) != 0, row.real(4), split_words(row.text(7))});
      }, error))
    return false;
  for (const Member& m : old_members)
    for (const ResultRecord* r : fresh) {
      if (r->kind == "series") continue;
      const bool same = m.result_id.empty()
                            ? m.has_time && r->machine == m.machine && r->time_s == m.time_s && r->plane == m.plane
                            : r->id == m.result_id;
      if (same) links.insert({{m.series_id, m.index, r->id}, {r->machine, &m.joint_effects}});
    }
  if (links.empty()) return true;
  std::vector<SqlValue> link_rows;
  std::set<std::pair<std::string, std::string>> recount;  // (machine, effect)
  for (const auto& [key, link] : links) {
    const auto& [series_id, index, result_id] = key;
    link_rows.insert(link_rows.end(), {SqlValue::of(series_id), SqlValue::of_int(index), SqlValue::of(result_id)});
    if (link.effects->empty()) continue;
    std::vector<SqlValue> params = {SqlValue::of(series_id), SqlValue::of(result_id)};
    for (const std::string& effect : *link.effects) {
      params.push_back(SqlValue::of(effect));
      recount.insert({link.machine, effect});
    }
    long long changed = 0;
    if (!exec(rows_text(sql::kSupersede, link.effects->size()), params, nullptr, &changed, error)) return false;
  }
  if (!exec_rows(sql::kInsertMemberResults, 3, link_rows, nullptr, error)) return false;
  for (const auto& [machine, effect] : recount)
    if (!exec(sql::kRecountSeries, {SqlValue::of(machine), SqlValue::of(effect)}, nullptr, nullptr, error))
      return false;
  return true;
}

bool SqlStore::list(const ListFilter& f, std::vector<ResultRecord>& out, std::string& error) {
  out.clear();
  const long long limit = f.limit ? static_cast<long long>(f.limit) : INT64_MAX;
  return exec(sql::kList,
              {SqlValue::of(f.machine), SqlValue::of(f.machine), SqlValue::of(f.since_s), SqlValue::of_int(limit)},
              [&](const SqlRow& r) {
                out.push_back(summary_of(r));
                out.back().kind = r.text(8);
                out.back().series_tests = r.integer(9);
                out.back().member_of = r.text(10);
              }, nullptr, error);
}

bool SqlStore::series(const std::string& machine, const std::string& effect, std::string& param,
                      std::vector<SeriesValue>& out, std::string& error) {
  out.clear();
  if (param.empty()) {
    if (!exec(sql::kFirstParam, {SqlValue::of(machine), SqlValue::of(effect)},
              [&](const SqlRow& r) { param = r.text(0); }, nullptr, error))
      return false;
    if (param.empty()) return true;  // no such series
  }
  return exec(sql::kSeries, {SqlValue::of(machine), SqlValue::of(effect), SqlValue::of(param)},
              [&](const SqlRow& r) { out.push_back({machine, effect, param, r.real(0), r.real(1)}); }, nullptr,
              error);
}

bool SqlStore::refresh_summaries(std::size_t& refitted, std::string& error) {
  refitted = 0;
  std::vector<std::pair<std::string, std::string>> stale;
  if (!exec(sql::kStaleSeries, {}, [&](const SqlRow& r) { stale.emplace_back(r.text(0), r.text(1)); }, nullptr,
            error))
    return false;
  if (stale.empty()) return true;
  // Read and fit first, then write every fit in one transaction that starts
  // with a write (SQLite then waits for a concurrent writer instead of
  // failing to upgrade a read).
  struct Fit {
    long long points = 0;
    Trend trend;
    double last_s = 0;
  };
  std::vector<Fit> fits(stale.size());
  std::vector<TrendPoint> points;
  for (std::size_t i = 0; i < stale.size(); ++i) {
    points.clear();
    if (!exec(sql::kFirstParamSeries, {SqlValue::of(stale[i].first), SqlValue::of(stale[i].second)},
              [&](const SqlRow& r) { points.push_back({r.real(0), r.real(1)}); }, nullptr, error))
      return false;
    // fit_points: the points read; a collector adding one meanwhile leaves the series stale.
    fits[i] = {static_cast<long long>(points.size()), fit_trend(points, 0), points.empty() ? 0 : points.back().time_s};
    fits[i].trend.residual.clear();  // not stored
  }
  auto fail = [&] {
    std::string ignored;
    exec("ROLLBACK", ignored);
    refitted = 0;
    return false;
  };
  if (!exec("BEGIN", error)) return false;
  for (std::size_t i = 0; i < stale.size(); ++i) {
    const Trend& t = fits[i].trend;
    if (!exec(sql::kStoreFit,
              {SqlValue::of_int(fits[i].points), SqlValue::of_int(t.fitted ? 1 : 0),
               SqlValue::of_int(t.significant ? 1 : 0), SqlValue::of(t.t0_s), SqlValue::of(t.level),
               SqlValue::of(t.level_u), SqlValue::of(t.slope_per_day), SqlValue::of(t.slope_u),
               SqlValue::of(t.cov_level_slope), SqlValue::of(fits[i].last_s), SqlValue::of(stale[i].first),
               SqlValue::of(stale[i].second)},
              nullptr, nullptr, error))
      return fail();
    ++refitted;
  }
  return exec("COMMIT", error) || fail();
}

bool SqlStore::summaries(std::vector<ResultRecord>& machines, std::vector<SeriesSummary>& series,
                         std::string& error) {
  machines.clear();
  series.clear();
  if (!exec(sql::kMachines, {}, [&](const SqlRow& r) { machines.push_back(summary_of(r)); }, nullptr, error))
    return false;
  return exec(sql::kSeriesSummaries, {}, [&](const SqlRow& r) {
    SeriesSummary s;
    s.machine = r.text(0);
    s.effect = r.text(1);
    s.points = r.integer(2);
    s.last_time_s = r.real(3);
    s.last_value = r.real(4);
    s.fit_points = r.integer(5);
    s.fit.points = static_cast<std::size_t>(s.fit_points);
    s.fit.fitted = r.integer(6) != 0;
    s.fit.significant = r.integer(7) != 0;
    s.fit.t0_s = r.real(8);
    s.fit.level = r.real(9);
    s.fit.level_u = r.real(10);
    s.fit.slope_per_day = r.real(11);
    s.fit.slope_u = r.real(12);
    s.fit.cov_level_slope = r.real(13);
    s.fit_last_s = r.real(14);
    series.push_back(std::move(s));
  }, nullptr, error);
}

bool SqlStore::json_of(const std::string& id, std::string& json, std::string& error) {
  json.clear();
  return exec(sql::kJsonOf, {SqlValue::of(id)}, [&](const SqlRow& r) { json = r.text(0); }, nullptr, error);
}

}  // namespace circdiag::history
