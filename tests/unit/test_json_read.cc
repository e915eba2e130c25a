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
