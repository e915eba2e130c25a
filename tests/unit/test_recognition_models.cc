// Model files: a small training round-trips through save/load with the same
// answers; corrupt, truncated, wrong-version and other-features files are
// refused, and through the CLI they give exit 2 and one clear line.
#define BOOST_TEST_MODULE recognition_models
#include <boost/test/unit_test.hpp>

#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "recognition/evaluation.h"

using namespace circdiag;
using namespace circdiag::recognition;
namespace fs = std::filesystem;

namespace {
std::string temp_dir() {
  char tmpl[] = "/tmp/circdiag-rec-models-XXXXXX";
  char* d = mkdtemp(tmpl);
  BOOST_REQUIRE(d != nullptr);
  return d;
}

std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

void spit(const std::string& path, const std::string& text) { std::ofstream(path, std::ios::binary) << text; }

// Runs the CLI; returns the exit code and the stderr text.
int run(const std::string& args, std::string& err) {
  const std::string err_file = fs::temp_directory_path() / ("circdiag-rec-err-" + std::to_string(getpid()));
  std::string cmd = std::string(CIRCDIAG_BINARY) + " " + args + " >/dev/null 2>" + err_file;
  int status = std::system(cmd.c_str());
  err = slurp(err_file);
  fs::remove(err_file);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

int lines(const std::string& s) {
  int n = 0;
  for (char c : s) n += c == '\n';
  return n;
}

const Models& small_models() {
  static Models m;
  static bool trained = false;
  if (!trained) {
    TrainingSettings s;
    s.svm_machines_per_class = 8;
    s.rbf_composite_machines = 40;
    s.novelty_centres_per_class = 2;
    s.calibration_per_class = 4;
    s.calibration_composites = 10;
    s.rbf.hidden_units = 15;  // the paper's size (the default needs more samples)
    TrainingReport report;
    std::string error;
    BOOST_REQUIRE_MESSAGE(train_models(s, m, report, error), error);
    trained = true;
  }
  return m;
}

struct ModelDir {
  std::string dir = temp_dir();
  ModelDir() {
    std::string error;
    BOOST_REQUIRE_MESSAGE(save_models(dir, small_models(), error), error);
  }
  ~ModelDir() { fs::remove_all(dir); }
  std::string svm() const { return dir + "/" + kSvmFileName; }
  std::string rbf() const { return dir + "/" + kRbfFileName; }
};
}  // namespace

BOOST_AUTO_TEST_CASE(round_trip) {
  ModelDir d;
  Models loaded;
  std::string error;
  BOOST_REQUIRE_MESSAGE(load_models(d.dir, loaded, error), error);
  const Models& m = small_models();
  BOOST_TEST(loaded.svm.c == m.svm.c);
  BOOST_TEST(loaded.svm.gamma == m.svm.gamma);
  BOOST_TEST(loaded.svm.training == m.svm.training);
  BOOST_TEST(loaded.rbf.centres.rows() == 15);
  BOOST_TEST((loaded.rbf.centres - m.rbf.centres).cwiseAbs().maxCoeff() == 0.0);
  BOOST_TEST((loaded.rbf.weights - m.rbf.weights).cwiseAbs().maxCoeff() == 0.0);
  BOOST_TEST((loaded.rbf.widths - m.rbf.widths).cwiseAbs().maxCoeff() == 0.0);
  BOOST_TEST((loaded.rbf.theta - m.rbf.theta).cwiseAbs().maxCoeff() == 0.0);
  // Same answers on machines neither saw.
  MachineSet test;
  BOOST_REQUIRE(featurize(composite_machines(123456, 20), test, error, 2));
  for (const RunFeatures& f : test.features) {
    BOOST_TEST(loaded.svm.predict(f.cw) == m.svm.predict(f.cw));
    SvmAnswer la = loaded.svm.answer(f), ma = m.svm.answer(f);
    BOOST_TEST(la.answer == ma.answer);
    BOOST_TEST(la.confidence == ma.confidence, boost::test_tools::tolerance(1e-12));
    BOOST_TEST(loaded.rbf.confidence(f.cw) == m.rbf.confidence(f.cw),
               boost::test_tools::tolerance(1e-12));
    auto a = loaded.rbf.predict(f.cw), b = m.rbf.predict(f.cw);
    for (int k = 0; k < kClassCount; ++k) BOOST_TEST(a[k] == b[k], boost::test_tools::tolerance(1e-12));
  }
  // Saving what was loaded gives the same files.
  ModelDir again;
  BOOST_REQUIRE(save_models(again.dir, loaded, error));
  BOOST_TEST(slurp(again.rbf()) == slurp(d.rbf()));
  BOOST_TEST(slurp(again.svm()) == slurp(d.svm()));
}

BOOST_AUTO_TEST_CASE(files_say_what_they_were_trained_on) {
  ModelDir d;
  for (const std::string& p : {d.svm(), d.rbf()}) {
    std::string text = slurp(p);
    BOOST_TEST(text.find("format_version: 2") != std::string::npos);
    BOOST_TEST(text.find("calibration_rbf_activation") != std::string::npos);
    BOOST_TEST(text.find(feature_definition()) != std::string::npos);
    BOOST_TEST(text.find("seed=20151001") != std::string::npos);
  }
}

BOOST_AUTO_TEST_CASE(bad_files_are_refused_in_process) {
  std::string error;
  Models m;
  {
    ModelDir d;
    spit(d.svm(), "%YAML:1.0\n---\nformat: [unterminated\n");
    BOOST_TEST(!load_models(d.dir, m, error));
    BOOST_TEST(error.find("corrupt") != std::string::npos);
  }
  {
    ModelDir d;
    std::string text = slurp(d.rbf());
    spit(d.rbf(), text.substr(0, text.size() / 2));  // truncated in the middle of a matrix
    BOOST_TEST(!load_models(d.dir, m, error));
    BOOST_TEST_MESSAGE(error);
  }
  {
    ModelDir d;
    fs::remove(d.rbf());
    BOOST_TEST(!load_models(d.dir, m, error));
    BOOST_TEST(error.find("not found") != std::string::npos);
  }
  {  // the reject option's parts: missing, or a calibration out of order
    ModelDir d;
    std::string text = slurp(d.svm());
    std::string no_novelty = text;
    no_novelty.replace(no_novelty.find("novelty_class"), 13, "novelty_kind_");
    spit(d.svm(), no_novelty);
    BOOST_TEST(!load_models(d.dir, m, error));
    BOOST_TEST(error.find("reject option") != std::string::npos, error);
    std::string unsorted = text;
    const std::size_t at = unsorted.find("calibration_svm_margin: [");
    BOOST_REQUIRE(at != std::string::npos);
    unsorted.insert(at + 25, "1.0e+03, ");  // a large value first: not sorted
    spit(d.svm(), unsorted);
    BOOST_TEST(!load_models(d.dir, m, error));
    BOOST_TEST(error.find("reject option") != std::string::npos, error);
  }
}

BOOST_AUTO_TEST_CASE(cli_exit_2_with_one_line) {
  const std::string eval = "evaluate --cases 5 --no-sweep --physical 0 --models ";
  std::string err;
  {  // garbage
    ModelDir d;
    spit(d.svm(), std::string("\x89PNG\r\n\x1a\n garbage \x01\x02\x03", 20));
    BOOST_TEST(run(eval + d.dir, err) == 2);
    BOOST_TEST(lines(err) == 1, err);
    BOOST_TEST(err.find(kSvmFileName) != std::string::npos, err);
  }
  {  // trained on other features
    ModelDir d;
    std::string text = slurp(d.rbf());
    std::string def = feature_definition(), other = def;
    other.replace(other.find("16 sectors"), 10, "12 sectors");
    text.replace(text.find(def), def.size(), other);
    spit(d.rbf(), text);
    BOOST_TEST(run(eval + d.dir, err) == 2);
    BOOST_TEST(lines(err) == 1, err);
    BOOST_TEST(err.find("trained on other features") != std::string::npos, err);
  }
  {  // another format version
    ModelDir d;
    std::string text = slurp(d.svm());
    text.replace(text.find("format_version: 2"), 17, "format_version: 9");
    spit(d.svm(), text);
    BOOST_TEST(run(eval + d.dir, err) == 2);
    BOOST_TEST(lines(err) == 1, err);
    BOOST_TEST(err.find("format version 9") != std::string::npos, err);
  }
  {  // empty file, and a folder without models
    ModelDir d;
    spit(d.svm(), "");
    BOOST_TEST(run(eval + d.dir, err) == 2);
    BOOST_TEST(lines(err) == 1, err);
    BOOST_TEST(run(eval + "/nonexistent/circdiag-models", err) == 2);
    BOOST_TEST(lines(err) == 1, err);
  }
  // Bad arguments.
  BOOST_TEST(run("evaluate --cases many", err) == 2);
  BOOST_TEST(lines(err) == 1, err);
  BOOST_TEST(run("train --per-class 0", err) == 2);
  BOOST_TEST(lines(err) == 1, err);
  BOOST_TEST(run("train --config mine", err) == 2);
  BOOST_TEST(lines(err) == 1, err);
  BOOST_TEST(run("train --per-class 6 --composites 10", err) ==
             2);  // fewer machines than RBF centres
  BOOST_TEST(lines(err) == 1, err);
}

BOOST_AUTO_TEST_CASE(cli_train_writes_loadable_models) {
  const std::string dir = temp_dir();
  std::string err;
  BOOST_TEST(
      run("train --per-class 6 --composites 30 --rbf-centres 15 --calibration 4 --out " + dir,
          err) == 0,
      err);
  Models m;
  std::string error;
  BOOST_TEST(load_models(dir, m, error), error);
  fs::remove_all(dir);
}
