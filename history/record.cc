#include "record.h"

#include <openssl/evp.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <ctime>

#include "json_read.h"

namespace circdiag::history {

std::string content_hash(const std::string& text) {
  unsigned char digest[EVP_MAX_MD_SIZE];
  unsigned int len = 0;
  EVP_Digest(text.data(), text.size(), digest, &len, EVP_sha256(), nullptr);
  static const char* kHex = "0123456789abcdef";
  std::string hex;
  for (unsigned int i = 0; i < len; ++i) {
    hex += kHex[digest[i] >> 4];
    hex += kHex[digest[i] & 15];
  }
  return hex;
}

namespace {

// Reads `count` digits at text[pos] into v.
bool digits(const std::string& text, std::size_t& pos, int count, int& v) {
  v = 0;
  for (int k = 0; k < count; ++k, ++pos) {
    if (pos >= text.size() || !std::isdigit(static_cast<unsigned char>(text[pos]))) return false;
    v = v * 10 + (text[pos] - '0');
  }
  return true;
}

// Control bytes become blanks; at most 200 bytes (the CSV header's rule).
std::string clean_name(std::string s) {
  if (s.size() > 200) s.resize(200);
  for (char& c : s)
    if (static_cast<unsigned char>(c) < 32 || c == 127) c = ' ';
  return s;
}

}  // namespace

bool parse_iso_time(const std::string& text, double& unix_s) {
  std::size_t pos = 0;
  int year = 0, month = 0, day = 0, hour = 0, minute = 0, second = 0;
  if (!digits(text, pos, 4, year) || pos >= text.size() || text[pos++] != '-' || !digits(text, pos, 2, month) ||
      pos >= text.size() || text[pos++] != '-' || !digits(text, pos, 2, day))
    return false;
  if (month < 1 || month > 12 || day < 1 || day > 31 || year < 1970 || year > 9999) return false;
  double fraction = 0, offset_s = 0;
  if (pos < text.size()) {
    if (text[pos] != 'T' && text[pos] != ' ') return false;
    ++pos;
    if (!digits(text, pos, 2, hour) || pos >= text.size() || text[pos++] != ':' || !digits(text, pos, 2, minute))
      return false;
    if (pos < text.size() && text[pos] == ':') {
      ++pos;
      if (!digits(text, pos, 2, second)) return false;
      if (pos < text.size() && (text[pos] == '.' || text[pos] == ',')) {
        ++pos;
        double scale = 0.1;
        if (pos >= text.size() || !std::isdigit(static_cast<unsigned char>(text[pos]))) return false;
        while (pos < text.size() && std::isdigit(static_cast<unsigned char>(text[pos]))) {
          fraction += scale * (text[pos++] - '0');
          scale /= 10;
        }
      }
    }
    if (hour > 23 || minute > 59 || second > 60) return false;
    if (pos < text.size() && text[pos] == 'Z') {
      ++pos;
    } else if (pos < text.size() && (text[pos] == '+' || text[pos] == '-')) {
      const double sign = text[pos++] == '+' ? 1 : -1;
      int oh = 0, om = 0;
      if (!digits(text, pos, 2, oh)) return false;
      if (pos < text.size() && text[pos] == ':') ++pos;
      if (pos < text.size() && !digits(text, pos, 2, om)) return false;
      if (oh > 18 || om > 59) return false;
      offset_s = sign * (oh * 3600 + om * 60);
    } else if (pos < text.size()) {
      return false;
    }
    if (pos != text.size()) return false;
  }
  std::tm tm{};
  tm.tm_year = year - 1900;
  tm.tm_mon = month - 1;
  tm.tm_mday = day;
  tm.tm_hour = hour;
  tm.tm_min = minute;
  tm.tm_sec = second;
  const time_t t = timegm(&tm);
  if (tm.tm_mday != day) return false;  // 2026-02-31 normalised to March
  unix_s = static_cast<double>(t) + fraction - offset_s;
  return true;
}

std::string format_iso_time(double unix_s, bool date_only) {
  if (!std::isfinite(unix_s) || std::fabs(unix_s) > 2.5e11) return "invalid";
  const time_t t = static_cast<time_t>(std::floor(unix_s));
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[40];
  std::strftime(buf, sizeof buf, date_only ? "%Y-%m-%d" : "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

namespace {

// verdict.ok and verdict.reasons (joined by "; ", each after `prefix`).
void read_verdict(const JsonValue& verdict, const std::string& prefix, bool& ok, std::string& reasons) {
  const JsonValue* o = verdict.find("ok");
  ok = o && o->kind == JsonValue::Kind::boolean && o->boolean;
  if (const JsonValue* list = verdict.find("reasons"); list && list->is_array())
    for (const JsonValue& reason : list->items)
      if (reason.is_string()) reasons += (reasons.empty() ? "" : "; ") + prefix + clean_name(reason.text);
}

// Every numeric parameter of model.effects, in the file's order (rank 0: the first).
void read_values(const JsonValue& effects, std::vector<EffectValue>& out) {
  for (const JsonValue& e : effects.items) {
    const std::string name = e.string_or("name", "");
    const JsonValue* params = e.find("params");
    if (name.empty() || !params || !params->is_object()) continue;
    int rank = 0;
    for (const auto& [param, v] : params->members)
      if (v.is_number() && std::isfinite(v.number)) out.push_back({clean_name(name), clean_name(param), rank++, v.number});
  }
}

// An ISO 8601 time of the JSON (`what` names it in the error); "" is none.
bool read_time(const std::string& when, const char* what, double& t, std::string& error) {
  if (!when.empty() && !parse_iso_time(when, t)) {
    error = std::string(what) + " '" + clean_name(when) + "' is not an ISO 8601 time";
    return false;
  }
  return true;
}

// A series result (docs/series.md; circle_diag adds `circdiag` and
// `verdict`): machine series.machine, else its tests'; time series.time,
// else the latest test's, else circdiag.captured_at; plane the tests'
// planes joined ("XY+ZX+YZ"); verdict its own, else every test's own (the
// reasons after the test's label).
bool parse_series(const JsonValue& root, const JsonValue& effects, const std::string& fallback_machine,
                  double fallback_time_s, ResultRecord& out, std::string& error) {
  out.kind = "series";
  const JsonValue& series = *root.find("series");
  const JsonValue& tests = *root.find("tests");
  const JsonValue* joint_tests = root.find("joint_tests");
  const JsonValue* cd = root.find("circdiag");
  const JsonValue* ids = cd ? cd->find("test_result_ids") : nullptr;
  out.machine = clean_name(series.string_or("machine", ""));
  std::string when = series.string_or("time", "");
  double t = 0, latest_test_s = -1e300;
  std::string planes;
  bool all_ok = !tests.items.empty();
  std::string test_reasons;
  for (std::size_t i = 0; i < tests.items.size(); ++i) {
    const JsonValue& r = tests.items[i];
    const JsonValue* test = r.find("test");
    if (!test || !test->is_object()) {
      error = "series test " + std::to_string(i) + " is not a circdiag result (no test)";
      return false;
    }
    SeriesMember m;
    m.index = static_cast<int>(i);
    m.plane = clean_name(test->string_or("plane", "XY"));
    m.machine = clean_name(test->string_or("machine", ""));
    if (out.machine.empty()) out.machine = m.machine;
    if (!read_time(test->string_or("time", ""), "series test time", m.time_s, error)) return false;
    m.has_time = !test->string_or("time", "").empty();
    if (m.has_time) latest_test_s = std::max(latest_test_s, m.time_s);
    if (joint_tests && joint_tests->is_array() && i < joint_tests->items.size())
      m.label = clean_name(joint_tests->items[i].string_or("label", ""));
    if (m.label.empty()) m.label = m.plane;
    if (ids && ids->is_array() && i < ids->items.size() && ids->items[i].is_string())
      m.result_id = clean_name(ids->items[i].text);
    if (planes.find(m.plane) == std::string::npos) planes += (planes.empty() ? "" : "+") + m.plane;
    bool ok = false;
    if (const JsonValue* verdict = r.find("verdict")) read_verdict(*verdict, m.label + ": ", ok, test_reasons);
    all_ok = all_ok && ok;
    out.members.push_back(std::move(m));
  }
  // Which library effects each test shares in the joint model (model.effects[].effect and .tests).
  for (const JsonValue& e : effects.items) {
    const std::string library = clean_name(e.string_or("effect", e.string_or("name", "")));
    const JsonValue* seen = e.find("tests");
    if (library.empty() || !seen || !seen->is_array()) continue;
    for (const JsonValue& k : seen->items)
      if (k.is_number() && k.number >= 0 && k.number < static_cast<double>(out.members.size())) {
        std::vector<std::string>& joint = out.members[static_cast<std::size_t>(k.number)].joint_effects;
        if (std::find(joint.begin(), joint.end(), library) == joint.end()) joint.push_back(library);
      }
  }
  if (out.machine.empty()) out.machine = clean_name(fallback_machine.empty() ? "unknown" : fallback_machine);
  for (SeriesMember& m : out.members)
    if (m.machine.empty()) m.machine = out.machine;
  if (!read_time(when, "series.time", t, error)) return false;
  if (when.empty() && latest_test_s > -1e300) {
    t = latest_test_s;
    when = "tests";
  }
  if (when.empty() && cd) {
    when = cd->string_or("captured_at", "");
    if (!read_time(when, "circdiag.captured_at", t, error)) return false;
  }
  out.time_s = when.empty() ? fallback_time_s : t;
  out.time_utc = format_iso_time(out.time_s);
  out.plane = planes.empty() ? "XY" : planes;
  if (const JsonValue* verdict = root.find("verdict")) {
    read_verdict(*verdict, "", out.verdict_ok, out.reasons);
  } else {
    out.verdict_ok = all_ok;
    out.reasons = test_reasons;
  }
  read_values(effects, out.values);
  return true;
}

}  // namespace

bool parse_result(const std::string& json, const std::string& fallback_machine, double fallback_time_s,
                  ResultRecord& out, bool& not_a_result, std::string& error) {
  out = ResultRecord{};
  not_a_result = false;
  JsonValue root;
  if (!parse_json(json, root, error)) return false;
  const JsonValue* test = root.find("test");
  const JsonValue* model = root.find("model");
  const JsonValue* effects = model ? model->find("effects") : nullptr;
  const JsonValue* series = root.find("series");
  const JsonValue* tests = root.find("tests");
  const bool is_series = !test && series && series->is_object() && tests && tests->is_array();
  if ((!is_series && (!test || !test->is_object())) || !effects || !effects->is_array()) {
    not_a_result = true;
    error = "not a circdiag result (no test, or series and tests, and model.effects)";
    return false;
  }
  std::string source;
  if (const JsonValue* cd = root.find("circdiag")) source = cd->string_or("measured_by", "");
  if (is_series) {
    if (!parse_series(root, *effects, fallback_machine, fallback_time_s, out, error)) return false;
    out.json = json;
    out.id = content_hash(json);
    out.source = clean_name(source.empty() ? "joint" : source);
    return true;
  }
  out.json = json;
  out.id = content_hash(json);
  out.machine = clean_name(test->string_or("machine", ""));
  if (out.machine.empty()) out.machine = clean_name(fallback_machine.empty() ? "unknown" : fallback_machine);
  std::string when = test->string_or("time", "");
  if (when.empty())
    if (const JsonValue* cd = root.find("circdiag")) when = cd->string_or("captured_at", "");
  double t = 0;
  if (!read_time(when, "test.time", t, error)) return false;
  out.time_s = when.empty() ? fallback_time_s : t;
  out.time_utc = format_iso_time(out.time_s);
  out.plane = clean_name(test->string_or("plane", "XY"));
  if (const std::string s = test->string_or("source", ""); !s.empty()) source = s;
  out.source = clean_name(source.empty() ? "joint" : source);
  if (const JsonValue* verdict = root.find("verdict")) read_verdict(*verdict, "", out.verdict_ok, out.reasons);
  read_values(*effects, out.values);
  if (const JsonValue* iso = root.find("iso230_4")) {
    const double g = iso->number_or("G_bidirectional_um", NAN);
    if (std::isfinite(g)) out.values.push_back({"circularity", "um", 0, g});
  }
  return true;
}

}  // namespace circdiag::history
