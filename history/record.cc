#include "record.h"

#include <openssl/evp.h>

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

bool parse_result(const std::string& json, const std::string& fallback_machine, double fallback_time_s,
                  ResultRecord& out, bool& not_a_result, std::string& error) {
  out = ResultRecord{};
  not_a_result = false;
  JsonValue root;
  if (!parse_json(json, root, error)) return false;
  const JsonValue* test = root.find("test");
  const JsonValue* model = root.find("model");
  const JsonValue* effects = model ? model->find("effects") : nullptr;
  if (!test || !test->is_object() || !effects || !effects->is_array()) {
    not_a_result = true;
    error = "not a circdiag result (no test and model.effects)";
    return false;
  }
  out.json = json;
  out.id = content_hash(json);
  out.machine = clean_name(test->string_or("machine", ""));
  if (out.machine.empty()) out.machine = clean_name(fallback_machine.empty() ? "unknown" : fallback_machine);
  std::string when = test->string_or("time", "");
  if (when.empty())
    if (const JsonValue* cd = root.find("circdiag")) when = cd->string_or("captured_at", "");
  double t = 0;
  if (!when.empty() && !parse_iso_time(when, t)) {
    error = "test.time '" + clean_name(when) + "' is not an ISO 8601 time";
    return false;
  }
  out.time_s = when.empty() ? fallback_time_s : t;
  out.time_utc = format_iso_time(out.time_s);
  out.plane = clean_name(test->string_or("plane", "XY"));
  std::string source = test->string_or("source", "");
  if (source.empty())
    if (const JsonValue* cd = root.find("circdiag")) source = cd->string_or("measured_by", "");
  out.source = clean_name(source.empty() ? "joint" : source);
  if (const JsonValue* verdict = root.find("verdict")) {
    const JsonValue* ok = verdict->find("ok");
    out.verdict_ok = ok && ok->kind == JsonValue::Kind::boolean && ok->boolean;
    if (const JsonValue* reasons = verdict->find("reasons"); reasons && reasons->is_array())
      for (const JsonValue& reason : reasons->items)
        if (reason.is_string()) out.reasons += (out.reasons.empty() ? "" : "; ") + clean_name(reason.text);
  }
  for (const JsonValue& e : effects->items) {
    const std::string name = e.string_or("name", "");
    const JsonValue* params = e.find("params");
    if (name.empty() || !params || !params->is_object()) continue;
    int rank = 0;
    for (const auto& [param, v] : params->members)
      if (v.is_number() && std::isfinite(v.number)) out.values.push_back({clean_name(name), clean_name(param), rank++, v.number});
  }
  if (const JsonValue* iso = root.find("iso230_4")) {
    const double g = iso->number_or("G_bidirectional_um", NAN);
    if (std::isfinite(g)) out.values.push_back({"circularity", "um", 0, g});
  }
  return true;
}

}  // namespace circdiag::history
