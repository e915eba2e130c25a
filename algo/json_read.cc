// JSON reading on nlohmann-json's parser (its SAX interface: strict RFC 8259,
// so NaN, inf, hex, a leading '+' or '0' and a bare '.5' are refused), into
// circdiag's JsonValue, with circdiag's own limit on nesting. The size is
// bounded by the callers (a result file is read only up to 16 MB).
#include "json_read.h"

#include <nlohmann/json.hpp>

#include "effect.h"  // printable_message

namespace circdiag {

const JsonValue* JsonValue::find(const std::string& key) const {
  if (kind != Kind::object) return nullptr;
  for (const auto& m : members)
    if (m.first == key) return &m.second;
  return nullptr;
}

double JsonValue::number_or(const std::string& key, double fallback) const {
  const JsonValue* v = find(key);
  return v && v->is_number() ? v->number : fallback;
}

std::string JsonValue::string_or(const std::string& key, const std::string& fallback) const {
  const JsonValue* v = find(key);
  return v && v->is_string() ? v->text : fallback;
}

namespace {

constexpr std::size_t kMaxDepth = 64;  // a value nested deeper is refused

// Builds the JsonValue tree from nlohmann's SAX events. `open_` holds the
// containers being filled, outermost first (a container does not move while
// it is open: only its own children are added to).
class Builder {
 public:
  using json = nlohmann::json;
  explicit Builder(JsonValue& root) : root_(root) {}

  bool null() { return scalar(JsonValue{}); }
  bool boolean(bool b) {
    JsonValue v;
    v.kind = JsonValue::Kind::boolean;
    v.boolean = b;
    return scalar(std::move(v));
  }
  bool number_integer(json::number_integer_t n) { return number(static_cast<double>(n)); }
  bool number_unsigned(json::number_unsigned_t n) { return number(static_cast<double>(n)); }
  bool number_float(json::number_float_t x, const std::string&) { return number(x); }
  bool string(std::string& s) {
    JsonValue v;
    v.kind = JsonValue::Kind::string;
    v.text = std::move(s);
    return scalar(std::move(v));
  }
  bool binary(json::binary_t&) { return fail("binary data"); }
  bool start_object(std::size_t) { return open(JsonValue::Kind::object); }
  bool key(std::string& k) {
    open_.back()->members.emplace_back(std::move(k), JsonValue{});
    return true;
  }
  bool end_object() { return close(); }
  bool start_array(std::size_t) { return open(JsonValue::Kind::array); }
  bool end_array() { return close(); }
  bool parse_error(std::size_t position, const std::string&, const nlohmann::detail::exception& e) {
    // "[json.exception.parse_error.101] parse error at line 1, column 7: syntax
    // error while parsing value - invalid literal; last read: 'NaN'" or
    // "[json.exception.out_of_range.406] number overflow parsing '1e999'": the why.
    std::string why = e.what();
    if (!why.empty() && why[0] == '[' && why.find("] ") != std::string::npos) why = why.substr(why.find("] ") + 2);
    if (why.rfind("parse error", 0) == 0 && why.find(": ") != std::string::npos) why = why.substr(why.find(": ") + 2);
    position_ = position;
    return fail(why);
  }

  const std::string& error() const { return error_; }
  std::size_t position() const { return position_; }
  // Where the parser stopped, as a path: model.effects[backlash_x].params.um
  // (an array item that is an object with a "name" is called by it).
  const std::string& where() const { return where_; }

 private:
  std::string path() const {
    std::string o;
    for (std::size_t i = 0; i < open_.size(); ++i) {
      const JsonValue& c = *open_[i];
      const bool innermost = i + 1 == open_.size();
      if (c.kind == JsonValue::Kind::object) {
        if (!c.members.empty()) o += (o.empty() ? "" : ".") + c.members.back().first;
        continue;
      }
      const std::size_t n = c.items.size();
      if (innermost || n == 0) {
        o += "[" + std::to_string(n) + "]";  // the item being read
        continue;
      }
      const std::string name = c.items.back().string_or("name", "");
      o += "[" + (name.empty() ? std::to_string(n - 1) : name) + "]";
    }
    return o;
  }

  bool fail(const std::string& why) {
    if (error_.empty()) {
      error_ = why;
      if (where_.empty()) where_ = path();
    }
    return false;
  }
  // The place of the next value: the root, the next array item, or the
  // member whose key came last.
  JsonValue* slot() {
    if (open_.empty()) return &root_;
    JsonValue& parent = *open_.back();
    if (parent.kind == JsonValue::Kind::array) {
      parent.items.emplace_back();
      return &parent.items.back();
    }
    return &parent.members.back().second;
  }
  bool scalar(JsonValue v) {
    if (open_.size() > kMaxDepth) return fail("nested too deeply");
    *slot() = std::move(v);
    return true;
  }
  bool number(double x) {
    JsonValue v;
    v.kind = JsonValue::Kind::number;
    v.number = x;
    return scalar(std::move(v));
  }
  bool open(JsonValue::Kind kind) {
    if (open_.size() > kMaxDepth) return fail("nested too deeply");
    JsonValue* v = slot();
    v->kind = kind;
    open_.push_back(v);
    return true;
  }
  bool close() {
    open_.pop_back();
    return true;
  }

  JsonValue& root_;
  std::vector<JsonValue*> open_;
  std::string error_;
  std::size_t position_ = 0;
  std::string where_;
};

}  // namespace

bool parse_json(const std::string& text, JsonValue& out, std::string& error) {
  out = JsonValue{};
  Builder builder(out);
  bool ok = false;
  try {
    ok = nlohmann::json::sax_parse(text, &builder);
  } catch (const std::exception& e) {  // nlohmann reports through parse_error; this is a safety net
    ok = false;
    if (builder.error().empty()) error = std::string("not valid JSON: ") + e.what();
  }
  if (!ok) {
    if (!builder.error().empty())
      error = "not valid JSON" +
              (builder.position() ? " at byte " + std::to_string(builder.position()) : std::string()) +
              (builder.where().empty() ? "" : " (" + builder.where() + ")") + ": " + builder.error();
    error = printable_message(error);
    out = JsonValue{};
  }
  return ok;
}

}  // namespace circdiag
