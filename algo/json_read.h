// Reading JSON (circdiag's own result files, DESIGN.md "JSON result") into
// a small tree: objects (members in file order), arrays, strings, numbers,
// true/false/null. The parser is nlohmann-json's (strict RFC 8259: NaN,
// inf, hex, '+1', '01', '.5' are not JSON); nesting deeper than 64 is
// refused. Errors are values: parse_json returns false with a one-line
// message ("not valid JSON at byte N: ...") on malformed text. The text's
// size is bounded by the callers.
#pragma once
#include <map>
#include <memory>
#include <string>
#include <vector>

namespace circdiag {

struct JsonValue {
  enum class Kind { null, boolean, number, string, array, object } kind = Kind::null;
  bool boolean = false;
  double number = 0;
  std::string text;
  std::vector<JsonValue> items;                 // array
  std::vector<std::pair<std::string, JsonValue>> members;  // object, in file order

  bool is_object() const { return kind == Kind::object; }
  bool is_array() const { return kind == Kind::array; }
  bool is_number() const { return kind == Kind::number; }
  bool is_string() const { return kind == Kind::string; }
  // The member `key` of an object, or nullptr (also when this is no object).
  const JsonValue* find(const std::string& key) const;
  // find(key) as a number, or `fallback`.
  double number_or(const std::string& key, double fallback) const;
  std::string string_or(const std::string& key, const std::string& fallback) const;
};

bool parse_json(const std::string& text, JsonValue& out, std::string& error);

}  // namespace circdiag
