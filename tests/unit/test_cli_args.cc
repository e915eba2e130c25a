// The verbs' argument parsing (cli/args.cc), in process: what an accepted
// command holds (values, with tolerances) and that each refusal is one line.
// cli/args.cc is part of the circdiag program, not of the library: it is
// compiled into this test directly.
#define BOOST_TEST_MODULE cli_args
#include <boost/test/unit_test.hpp>
#include <cmath>

#include "../../cli/args.cc"

using namespace circdiag;
using namespace circdiag::cli;

namespace {
bool one_line(const std::string& e) { return !e.empty() && e.find('\n') == std::string::npos; }
}  // namespace

BOOST_AUTO_TEST_CASE(simulate_takes_the_numbers_given) {
  SimulateCommand c;
  std::string err;
  BOOST_REQUIRE_MESSAGE(
      parse_simulate({"--radius", "50", "--feed", "1000", "--center", "1.5,-2", "--noise", "0.3",
                      "--seed", "7", "--inject", "backlash_x=8", "-o", "run.csv"},
                     c, err),
      err);
  BOOST_TEST(c.options.radius_mm == 50.0, boost::test_tools::tolerance(1e-12));
  BOOST_TEST(c.options.feed_mm_min == 1000.0, boost::test_tools::tolerance(1e-12));
  BOOST_TEST(c.options.center_x_mm == 1.5, boost::test_tools::tolerance(1e-12));
  BOOST_TEST(c.options.center_y_mm == -2.0, boost::test_tools::tolerance(1e-12));
  BOOST_TEST(c.options.noise_um == 0.3, boost::test_tools::tolerance(1e-12));
  BOOST_TEST(c.options.seed == 7u);
  BOOST_TEST(effect_value(c.inject, "backlash_x", "um") == 8.0,
             boost::test_tools::tolerance(1e-12));
  BOOST_TEST(c.out_path == "run.csv");
}

BOOST_AUTO_TEST_CASE(simulate_refuses_what_it_cannot_run) {
  const std::vector<std::vector<std::string>> bad = {
      {"--radius", "-5", "-o", "x.csv"},
      {"--radius", "1e999", "-o", "x.csv"},
      {"--feed", "nan", "-o", "x.csv"},
      {"--radius", "20000", "-o", "x.csv"},
      {"--seed", "-1", "-o", "x.csv"},
      {"--seed", "1e10", "-o", "x.csv"},
      {"--radius", "10"},
      {"-o", ""},
      {"--radius", "10", "--radius", "20", "-o", "x.csv"},
      {"--radius", "10", "-o", "x.csv", "extra"},
      {"--frob\nnicate", "1", "-o", "x.csv"},
      {"--radius"},
  };
  for (const auto& args : bad) {
    SimulateCommand c;
    std::string err;
    BOOST_TEST(!parse_simulate(args, c, err), args.size());
    BOOST_TEST(one_line(err), err);
  }
}

BOOST_AUTO_TEST_CASE(analyze_takes_its_files_and_tolerances) {
  AnalyzeCommand c;
  std::string err;
  BOOST_REQUIRE(parse_analyze({"run.csv", "--json", "r.json", "--plot", "r.png",
                               "--tol-circularity", "12.5", "--effects", "all"},
                              c, err));
  BOOST_TEST(c.input == "run.csv");
  BOOST_TEST(c.json_path == "r.json");
  BOOST_TEST(c.plot_path == "r.png");
  BOOST_TEST(c.options.tolerances.circularity_um == 12.5, boost::test_tools::tolerance(1e-12));
  BOOST_TEST(c.options.effects == "all");
  BOOST_TEST(c.expect.test_radius_mm == 0.0);  // not checked unless asked
  BOOST_REQUIRE(parse_analyze({"run.csv", "--test-radius-mm", "50", "--test-feed-mm-min", "2000"}, c, err));
  BOOST_TEST(c.expect.test_radius_mm == 50.0, boost::test_tools::tolerance(1e-12));
  BOOST_TEST(c.expect.test_feed_mm_min == 2000.0, boost::test_tools::tolerance(1e-12));
  BOOST_TEST(!c.expect.from_ini);  // messages name the file's columns
  for (const std::vector<std::string>& args :
       std::vector<std::vector<std::string>>{{},
                                             {"a.csv", "b.csv"},
                                             {"a.csv", "--json", ""},
                                             {"a.csv", "--json", "x", "--json", "y"},
                                             {"a.csv", "--tol-circularity", "-1"},
                                             {"a.csv", "--test-radius-mm", "0"},
                                             {"a.csv", "--test-feed-mm-min", "fast"},
                                             {"a.csv", "--plot"}}) {
    BOOST_TEST(!parse_analyze(args, c, err));
    BOOST_TEST(one_line(err), err);
  }
}

BOOST_AUTO_TEST_CASE(image_needs_radius_and_scale_for_a_picture_only) {
  ImageCommand c;
  std::string err;
  BOOST_TEST(parse_image({"run.csv"}, c, err), err);
  BOOST_TEST(!c.picture);
  BOOST_TEST(!parse_image({"shot.PNG"}, c, err));
  BOOST_TEST(one_line(err));
  BOOST_REQUIRE(
      parse_image({"shot.PNG", "--radius", "150", "--scale", "0.5", "--trace", "red"}, c, err));
  BOOST_TEST(c.picture);
  BOOST_TEST(c.radius_mm == 150.0, boost::test_tools::tolerance(1e-12));
  BOOST_TEST(c.um_per_px == 0.5, boost::test_tools::tolerance(1e-12));
  BOOST_TEST(!parse_image({"shot.png", "--radius", "150", "--scale", "0"}, c, err));
  BOOST_TEST(
      !parse_image({"shot.png", "--radius", "150", "--scale", "1", "--trace", "green"}, c, err));
}

BOOST_AUTO_TEST_CASE(train_and_evaluate_counts_are_bounded) {
  TrainCommand t;
  EvaluateCommand e;
  std::string err;
  BOOST_REQUIRE(parse_train({"--per-class", "40", "--threads", "2"}, t, err));
  BOOST_TEST(t.per_class == 40);
  BOOST_TEST(t.threads == 2);
  BOOST_TEST(t.composites == -1);  // the default
  BOOST_TEST(!parse_train({"--per-class", "3"}, t, err));
  BOOST_TEST(!parse_train({"--threads", "9"}, t, err));
  BOOST_REQUIRE(parse_evaluate({"--cases", "50", "--no-sweep"}, e, err));
  BOOST_TEST(e.cases == 50);
  BOOST_TEST(e.no_sweep);
  BOOST_TEST(!parse_evaluate({"--no-sweep", "--no-sweep"}, e, err));
  BOOST_TEST(!parse_verb("frob\nnicate", {}, err));
  BOOST_TEST(one_line(err));
}

// parse_args reads the words with CLI11: its forms and its errors, each
// refusal one line naming the option.
BOOST_AUTO_TEST_CASE(cli11_reads_the_words_and_each_refusal_is_one_line) {
  Args a;
  std::string err;
  BOOST_REQUIRE_MESSAGE(parse_args({"--radius=50", "-5", "run.csv", "-o", "-2", "--json"},
                                   {"--radius", "-o"}, {"--json"}, a, err),
                        err);
  std::string v;
  BOOST_TEST((a.get("--radius", v) && v == "50"));
  BOOST_TEST((a.get("-o", v) && v == "-2"));  // a value is the next word, whatever it is
  BOOST_TEST(a.flag("--json"));
  BOOST_TEST((a.positional == std::vector<std::string>{"-5", "run.csv"}));
  const std::vector<std::pair<std::vector<std::string>, std::string>> bad = {
      {{"--radius"}, "--radius"},                 // no value
      {{"--radius", "1", "--radius", "2"}, "--radius"},
      {{"--json", "--json"}, "--json"},
      {{"--json=yes"}, "--json"},                 // a flag takes no value
      {{"--frob\nnicate", "1"}, "--frob"},
      {{"--"}, "--"},
      {{"---x"}, "---x"},
      {{"--help"}, "--help"},                     // a verb has no --help
  };
  for (const auto& [args, names] : bad) {
    BOOST_TEST(!parse_args(args, {"--radius", "-o"}, {"--json"}, a, err), args.front());
    BOOST_TEST(one_line(err), err);
    BOOST_TEST(err.find(names) != std::string::npos, err);
  }
}

// compensate and compare read their words as the other verbs do (CLI11):
// what an accepted command holds, and each refusal one line naming what is
// wrong. A result is a file, never a number: a word starting with '-' is
// an option.
BOOST_AUTO_TEST_CASE(compensate_and_compare_take_their_files) {
  CompensateCommand c;
  std::string err;
  BOOST_REQUIRE_MESSAGE(parse_compensate({"r.json", "--ini", "m.ini", "--write", "--out=new.ini"}, c, err), err);
  BOOST_TEST(c.result_path == "r.json");
  BOOST_TEST(c.ini_path == "m.ini");
  BOOST_TEST(c.out_path == "new.ini");
  BOOST_TEST(c.write);
  BOOST_REQUIRE_MESSAGE(parse_compensate({"--ini", "m.ini", "r.json"}, c, err), err);
  BOOST_TEST(!c.write);
  BOOST_TEST(c.out_path.empty());
  CompareCommand p;
  BOOST_REQUIRE_MESSAGE(parse_compare({"a.json", "--plot", "o.png", "b.json"}, p, err), err);
  BOOST_TEST(p.before_path == "a.json");
  BOOST_TEST(p.after_path == "b.json");
  BOOST_TEST(p.plot_path == "o.png");
  BOOST_REQUIRE_MESSAGE(parse_compare({"a.json", "b.json"}, p, err), err);
  BOOST_TEST(p.plot_path.empty());

  const std::vector<std::pair<std::vector<std::string>, std::string>> bad_compensate = {
      {{"r.json", "--ini"}, "'--ini' needs a value"},
      {{"r.json", "--ini", "m.ini", "--out"}, "'--out' needs a value"},
      {{"r.json", "--ini", "m.ini", "--bogus"}, "unknown option '--bogus'"},
      {{"-5", "--ini", "m.ini"}, "unknown option '-5'"},
      {{"r.json", "s.json", "--ini", "m.ini"}, "unexpected argument 's.json'"},
      {{"r.json"}, "usage: circdiag compensate"},
      {{"--ini", "m.ini"}, "usage: circdiag compensate"},
      {{}, "usage: circdiag compensate"},
      {{"r.json", "--ini", "m.ini", "--out", "n.ini"}, "--out needs --write"},
      {{"r.json", "--ini", "m.ini", "--write=yes"}, "'--write' takes no value"},
      {{"r.json", "--ini", "a.ini", "--ini", "b.ini"}, "'--ini' is given twice"},
      {{"r.json", "--ini", "m.ini", "--fr\nob"}, "--fr"},
  };
  for (const auto& [args, says] : bad_compensate) {
    BOOST_TEST(!parse_compensate(args, c, err), says);
    BOOST_TEST(one_line(err), err);
    BOOST_TEST(err.find(says) != std::string::npos, err);
    BOOST_TEST(!parse_verb("compensate", args, err), says);
  }
  const std::vector<std::pair<std::vector<std::string>, std::string>> bad_compare = {
      {{"a.json", "b.json", "--plot"}, "'--plot' needs a value"},
      {{"a.json", "-", "b.json"}, "unknown option '-'"},
      {{"a.json", "b.json", "--bogus"}, "unknown option '--bogus'"},
      {{"a.json"}, "usage: circdiag compare"},
      {{"a.json", "b.json", "c.json"}, "usage: circdiag compare"},
      {{"a.json", ""}, "usage: circdiag compare"},
  };
  for (const auto& [args, says] : bad_compare) {
    BOOST_TEST(!parse_compare(args, p, err), says);
    BOOST_TEST(one_line(err), err);
    BOOST_TEST(err.find(says) != std::string::npos, err);
    BOOST_TEST(!parse_verb("compare", args, err), says);
  }
}
