// The result JSON reader takes JSON numbers only: strtod alone would also take
// NaN, inf, hex and a leading '+', which are not JSON (issue 20: a result file
// with NaN was read as a number).
#define BOOST_TEST_MODULE json_read
#include <boost/test/unit_test.hpp>
#include <cmath>

#include "json_read.h"

using namespace circdiag;

namespace {
bool number_of(const std::string& text, double& out) {
  JsonValue doc;
  std::string err;
  if (!parse_json("{\"v\": " + text + "}", doc, err)) return false;
  const JsonValue* v = doc.find("v");
  if (!v || !v->is_number()) return false;
  out = v->number;
  return true;
}
}  // namespace

BOOST_AUTO_TEST_CASE(json_numbers_are_read_with_their_values) {
  const std::pair<const char*, double> cases[] = {
      {"0", 0},      {"-0", 0},          {"8.0", 8},    {"-12.5", -12.5},
      {"1e3", 1000}, {"2.5E-3", 0.0025}, {"7e+2", 700}, {"123456789", 123456789}};
  for (const auto& c : cases) {
    double v = -1;
    BOOST_TEST_CONTEXT(c.first) {
      BOOST_TEST(number_of(c.first, v));
      BOOST_TEST(v == c.second, boost::test_tools::tolerance(1e-12));
    }
  }
}

BOOST_AUTO_TEST_CASE(what_strtod_takes_but_json_does_not_is_refused) {
  for (const char* bad : {"NaN", "nan", "-nan", "inf", "-inf", "Infinity", "0x10", "+1", "01", ".5",
                          "1.", "1e", "1e+", "-", "--1", "1.5.2"}) {
    double v = 0;
    BOOST_TEST_CONTEXT(bad) { BOOST_TEST(!number_of(bad, v)); }
  }
}

BOOST_AUTO_TEST_CASE(a_document_is_read_with_its_values_in_file_order) {
  JsonValue doc;
  std::string err;
  BOOST_TEST_REQUIRE(parse_json(R"({"b": [1, 2.5, "x\u00e9\n"], "a": {"t": true, "n": null}, "z": -3e2})", doc, err),
                     err);
  BOOST_TEST_REQUIRE(doc.members.size() == 3u);
  BOOST_TEST(doc.members[0].first == "b");  // file order, not sorted
  BOOST_TEST(doc.members[1].first == "a");
  const JsonValue* b = doc.find("b");
  BOOST_TEST_REQUIRE((b && b->is_array() && b->items.size() == 3u));
  BOOST_TEST(b->items[0].number == 1.0, boost::test_tools::tolerance(1e-12));
  BOOST_TEST(b->items[1].number == 2.5, boost::test_tools::tolerance(1e-12));
  BOOST_TEST(b->items[2].text == "x\xc3\xa9\n");
  const JsonValue* a = doc.find("a");
  BOOST_TEST_REQUIRE(a);
  BOOST_TEST(a->find("t")->boolean);
  BOOST_TEST((a->find("n")->kind == JsonValue::Kind::null));
  BOOST_TEST(doc.number_or("z", 0) == -300.0, boost::test_tools::tolerance(1e-12));
  BOOST_TEST(doc.number_or("missing", 7) == 7.0);
}

// Nesting is bounded (a hostile file cannot exhaust the stack): 64 levels
// below the top are read, deeper is refused, with one line.
BOOST_AUTO_TEST_CASE(nesting_deeper_than_64_is_refused_with_one_line) {
  auto nested = [](int levels) { return std::string(levels, '[') + "1" + std::string(levels, ']'); };
  JsonValue doc;
  std::string err;
  BOOST_TEST(parse_json(nested(64), doc, err), err);
  BOOST_TEST(!parse_json(nested(65), doc, err));
  BOOST_TEST(err.find("nested too deeply") != std::string::npos, err);
  BOOST_TEST(!parse_json(nested(100000), doc, err));
  BOOST_TEST(err.find('\n') == std::string::npos);
}

BOOST_AUTO_TEST_CASE(malformed_text_is_one_line_with_its_place) {
  for (const char* bad : {"{\"a\": 1,}", "{\"a\" 1}", "[1, 2", "\"open", "{\"a\": \"line\nbreak\"}", "", "1 2"}) {
    JsonValue doc;
    std::string err;
    BOOST_TEST_CONTEXT(bad) {
      BOOST_TEST(!parse_json(bad, doc, err));
      BOOST_TEST(err.rfind("not valid JSON", 0) == 0u, err);
      BOOST_TEST(err.find('\n') == std::string::npos, err);
      BOOST_TEST(err.size() < 400u);
    }
  }
}

// A value JSON cannot hold (1e999 overflows a double) is refused, and the
// message says where it is, by the names a user sees in the file.
BOOST_AUTO_TEST_CASE(an_overflowing_number_is_refused_with_its_place) {
  JsonValue doc;
  std::string err;
  BOOST_TEST(!parse_json(R"({"model": {"effects": [{"name": "center"}, {"name": "backlash_x", "params": {"um": 1e999}}]}})",
                         doc, err));
  BOOST_TEST(err.find("model.effects[backlash_x].params.um") != std::string::npos, err);
  BOOST_TEST(err.find("1e999") != std::string::npos, err);
  BOOST_TEST(!parse_json("[1, 2, -1e999]", doc, err));
  BOOST_TEST(err.find("[2]") != std::string::npos, err);
}
