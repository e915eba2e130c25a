#include "sql_store.h"

#include <cstdint>

#include "schema.h"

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
  if (version > sql::kSchemaVersion) {
    error = "the history database has schema version " + std::to_string(version) + ", newer than this circdiag's " +
            std::to_string(sql::kSchemaVersion);
    return false;
  }
  return true;
}

bool SqlStore::insert(const std::vector<ResultRecord>& records, std::size_t& added, std::string& error) {
  added = 0;
  if (!exec("BEGIN", error)) return false;
  auto fail = [&](const std::string& e) {
    std::string ignored;
    exec("ROLLBACK", ignored);
    error = e;
    added = 0;
    return false;
  };
  for (const ResultRecord& r : records) {
    long long changed = 0;
    std::string e;
    if (!exec(sql::kInsertResult,
              {SqlValue::of(r.id), SqlValue::of(r.machine), SqlValue::of(r.time_utc), SqlValue::of(r.time_s),
               SqlValue::of(r.plane), SqlValue::of(r.source), SqlValue::of_int(r.verdict_ok ? 1 : 0),
               SqlValue::of(r.reasons), SqlValue::of(r.json)},
              nullptr, &changed, e))
      return fail(e);
    if (changed == 0) continue;  // stored before
    ++added;
    for (const EffectValue& v : r.values)
      if (!exec(sql::kInsertValue,
                {SqlValue::of(r.id), SqlValue::of(r.machine), SqlValue::of(r.time_s), SqlValue::of(v.effect),
                 SqlValue::of(v.param), SqlValue::of_int(v.rank), SqlValue::of(v.value)},
                nullptr, nullptr, e))
        return fail(e);
  }
  if (!exec("COMMIT", error)) return fail(error);
  return true;
}

bool SqlStore::list(const ListFilter& f, std::vector<ResultRecord>& out, std::string& error) {
  out.clear();
  const long long limit = f.limit ? static_cast<long long>(f.limit) : INT64_MAX;
  return exec(sql::kList,
              {SqlValue::of(f.machine), SqlValue::of(f.machine), SqlValue::of(f.since_s), SqlValue::of_int(limit)},
              [&](const SqlRow& r) { out.push_back(summary_of(r)); }, nullptr, error);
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

bool SqlStore::latest_per_machine(std::vector<ResultRecord>& out, std::string& error) {
  out.clear();
  return exec(sql::kLatestPerMachine, {}, [&](const SqlRow& r) {
    ResultRecord rec = summary_of(r);
    if (out.empty() || out.back().machine != rec.machine) out.push_back(std::move(rec));  // ties: one
  }, nullptr, error);
}

bool SqlStore::first_params(const std::vector<std::string>& effects, std::vector<SeriesValue>& out,
                            std::string& error) {
  out.clear();
  for (const std::string& effect : effects) {
    std::string machine;  // rows come grouped by machine: one string per machine
    if (!exec(sql::kFirstParams, {SqlValue::of(effect)}, [&](const SqlRow& r) {
          std::string m = r.text(0);
          if (m != machine) machine = std::move(m);
          out.push_back({machine, effect, "", r.real(1), r.real(2)});
        }, nullptr, error))
      return false;
  }
  return true;
}

bool SqlStore::json_of(const std::string& id, std::string& json, std::string& error) {
  json.clear();
  return exec(sql::kJsonOf, {SqlValue::of(id)}, [&](const SqlRow& r) { json = r.text(0); }, nullptr, error);
}

}  // namespace circdiag::history
