// Issue 20, the command line's side: circdiag never destroys a user's file,
// stays inside its stated limits, and answers every bad input with exit 2
// and one line. Through the real binary (CIRCDIAG_BINARY) as a user runs
// it; every check compares values (exit codes, line counts, file identity
// and bytes, results within tolerances), never message texts.
#define BOOST_TEST_MODULE cli_safety
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>
#include <zlib.h>

#include <boost/test/unit_test.hpp>
#include <cstdlib>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "file_safety.h"
#include "json_read.h"
#include "simulator.h"
#include "trajectory.h"

using namespace circdiag;

namespace {

const std::string kDir = "cli_safety_files";

struct Outcome {
  int exit_code;
  std::string err;
  std::size_t lines() const {
    return static_cast<std::size_t>(std::count(err.begin(), err.end(), '\n'));
  }
};

std::string q(const std::string& s) {  // shell single quotes
  std::string r = "'";
  for (char c : s) r += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return r + "'";
}

// Runs `env circdiag args` in the test folder, with a 60 s bound.
Outcome run(const std::string& args, const std::string& env = "") {
  const std::string err_path = "stderr.txt";
  const std::string cmd = "cd " + kDir + " && " + env + " timeout 60 " + q(CIRCDIAG_BINARY) + " " +
                          args + " > stdout.txt 2> " + err_path;
  const int status = std::system(cmd.c_str());
  std::ifstream in(kDir + "/" + err_path);
  std::stringstream ss;
  ss << in.rdbuf();
  return {WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status), ss.str()};
}

std::string path(const std::string& name) { return kDir + "/" + name; }

std::string slurp(const std::string& name) {
  std::ifstream in(path(name), std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

void write(const std::string& name, const std::string& content) {
  std::ofstream(path(name), std::ios::binary) << content;
}

bool exists(const std::string& name) {
  struct stat st {};
  return lstat(path(name).c_str(), &st) == 0;
}

std::string csv_text() {
  Trajectory t;
  std::string err;
  SimOptions o;
  o.radius_mm = 10;
  o.feed_mm_min = 2000;
  EffectValues inject = {{"backlash_x", {{"um", 6.0}}}};
  simulate(o, inject, t, err);
  write_trajectory_csv(path("tmp_sim.csv"), t, err);
  return slurp("tmp_sim.csv");
}

// A result JSON's value at a path, NaN when absent.
double json_number(const std::string& name, const std::vector<std::string>& keys) {
  JsonValue doc;
  std::string err;
  if (!parse_json(slurp(name), doc, err)) return std::nan("");
  const JsonValue* v = &doc;
  for (const auto& k : keys) {
    v = v->find(k);
    if (!v) return std::nan("");
  }
  return v->is_number() ? v->number : std::nan("");
}

double backlash_x(const std::string& json) {
  JsonValue doc;
  std::string err;
  if (!parse_json(slurp(json), doc, err)) return std::nan("");
  const JsonValue* effects = doc.find("model") ? doc.find("model")->find("effects") : nullptr;
  if (!effects) return std::nan("");
  for (const auto& e : effects->items)
    if (e.string_or("name", "") == "backlash_x" && e.find("params"))
      return e.find("params")->number_or("um", NAN);
  return std::nan("");
}

// A PNG from raw chunks (for headers a decoder must never see).
std::string png_chunk(const char* type, const std::string& data) {
  std::string out;
  auto u32 = [&](std::uint32_t v) {
    for (int s = 24; s >= 0; s -= 8) out += static_cast<char>((v >> s) & 0xff);
  };
  u32(static_cast<std::uint32_t>(data.size()));
  std::string body = std::string(type, 4) + data;
  out += body;
  u32(static_cast<std::uint32_t>(
      crc32(0, reinterpret_cast<const Bytef*>(body.data()), static_cast<uInt>(body.size()))));
  return out;
}
std::string png_header_only(std::uint32_t w, std::uint32_t h) {
  std::string ihdr;
  for (std::uint32_t v : {w, h})
    for (int s = 24; s >= 0; s -= 8) ihdr += static_cast<char>((v >> s) & 0xff);
  ihdr += std::string("\x08\x00\x00\x00\x00", 5);
  return std::string("\x89PNG\r\n\x1a\n", 8) + png_chunk("IHDR", ihdr) +
         png_chunk("IDAT", std::string("\x78\x01", 2)) + png_chunk("IEND", "");
}

std::string encode(const cv::Mat& img, const char* ext = ".png") {
  std::vector<unsigned char> buf;
  cv::imencode(ext, img, buf);
  return std::string(buf.begin(), buf.end());
}

struct Setup {
  Setup() {
    std::system(("rm -rf " + kDir + " && mkdir -p " + kDir).c_str());
    write("run.csv", csv_text());
  }
};

}  // namespace

BOOST_TEST_GLOBAL_FIXTURE(Setup);

// ---- outputs cannot destroy inputs ---------------------------------------------

BOOST_AUTO_TEST_CASE(an_output_that_is_the_input_is_refused_and_the_input_kept) {
  const std::string before = slurp("run.csv");
  write("copy.csv", before);
  symlink("copy.csv", path("link.csv").c_str());
  link(path("copy.csv").c_str(), path("hard.csv").c_str());
  for (const std::string args :
       {"analyze copy.csv --json copy.csv", "analyze copy.csv --plot copy.csv",
        "analyze copy.csv --json link.csv", "analyze link.csv --json hard.csv",
        "fit copy.csv --effects center,backlash_x --json ./copy.csv",
        "image copy.csv --render hard.csv", "analyze copy.csv --json r1.json --plot r1.json"}) {
    Outcome o = run(args);
    BOOST_TEST(o.exit_code == 2, args << ": exit " << o.exit_code << " " << o.err);
    BOOST_TEST(o.lines() == 1u, args << ": " << o.err);
    BOOST_TEST((slurp("copy.csv") == before), args << ": the input changed");
  }
  struct stat st {};
  BOOST_TEST((lstat(path("link.csv").c_str(), &st) == 0 && S_ISLNK(st.st_mode)));
  BOOST_TEST(!exists("r1.json"));
}

// compare's overlay is refused when it is one of the results it compares
// (results that name their capture, as circle_diag's do, so that the plot
// would be drawn), before anything is read; a new name is written.
BOOST_AUTO_TEST_CASE(compare_never_draws_its_overlay_over_a_result) {
  const std::string result = "{\"circdiag\": {\"capture_csv\": \"run.csv\"}, \"model\": {\"effects\": []}}\n";
  write("before.json", result);
  write("after.json", result);
  link(path("after.json").c_str(), path("after-hard.json").c_str());
  for (const std::string args : {"compare before.json after.json --plot before.json",
                                 "compare before.json after.json --plot after-hard.json"}) {
    Outcome o = run(args);
    BOOST_TEST(o.exit_code == 2, args << ": exit " << o.exit_code << " " << o.err);
    BOOST_TEST(o.lines() == 1u, args << ": " << o.err);
    BOOST_TEST((slurp("before.json") == result && slurp("after.json") == result), args << ": a result changed");
  }
  Outcome o = run("compare before.json after.json --plot overlay.png");
  BOOST_TEST(o.exit_code == 0, o.err);
  BOOST_TEST(exists("overlay.png"));
}

BOOST_AUTO_TEST_CASE(only_regular_files_are_written) {
  mkdir(path("folder.json").c_str(), 0755);
  mkfifo(path("fifo.json").c_str(), 0644);
  for (const std::string out : {"/dev/null", "folder.json", "fifo.json", "folder.json/"}) {
    Outcome o = run("analyze run.csv --json " + out);
    BOOST_TEST(o.exit_code == 2, out << ": exit " << o.exit_code << " " << o.err);
    BOOST_TEST(o.lines() == 1u, out << ": " << o.err);
  }
  struct stat st {};
  BOOST_TEST((stat("/dev/null", &st) == 0 && S_ISCHR(st.st_mode)));
  BOOST_TEST((stat(path("folder.json").c_str(), &st) == 0 && S_ISDIR(st.st_mode)));
  BOOST_TEST((stat(path("fifo.json").c_str(), &st) == 0 && S_ISFIFO(st.st_mode)));
  Outcome o = run("simulate --radius 10 --feed 2000 -o /dev/null");
  BOOST_TEST(o.exit_code == 2);
}

BOOST_AUTO_TEST_CASE(a_symbolic_link_output_has_its_target_replaced_and_stays_a_link) {
  write("target.json", "old");
  symlink("target.json", path("latest.json").c_str());
  Outcome o = run("analyze run.csv --json latest.json");
  BOOST_TEST(o.exit_code == 0, o.err);
  struct stat st {};
  BOOST_TEST((lstat(path("latest.json").c_str(), &st) == 0 && S_ISLNK(st.st_mode)));
  BOOST_TEST(std::fabs(backlash_x("target.json") - 6.0) < 0.5);
  // A link to nothing: refused, nothing created.
  symlink("nowhere/none.json", path("dangling.json").c_str());
  o = run("analyze run.csv --json dangling.json");
  BOOST_TEST(o.exit_code == 2);
  BOOST_TEST(o.lines() == 1u);
  BOOST_TEST(!exists("nowhere"));
}

BOOST_AUTO_TEST_CASE(a_result_json_names_the_plot_written_with_it) {
  Outcome o = run("analyze run.csv --json set.json --plot set.png");
  BOOST_REQUIRE_MESSAGE(o.exit_code == 0, o.err);
  JsonValue doc;
  std::string err;
  BOOST_REQUIRE(parse_json(slurp("set.json"), doc, err));
  const JsonValue* files = doc.find("files");
  BOOST_REQUIRE(files != nullptr);
  const std::string plot = files->string_or("plot", "");
  BOOST_TEST(plot == "set.png");  // a file name, compared as a value
  const std::string png = slurp(plot);
  BOOST_TEST(png.size() > 1000u);
  BOOST_TEST((png.size() > 12 && png.compare(png.size() - 8, 4, "IEND") == 0));
  // The plot is written first: the JSON is the newer (or as new) file.
  struct stat sj {
  }, sp{};
  stat(path("set.json").c_str(), &sj);
  stat(path("set.png").c_str(), &sp);
  BOOST_TEST(sj.st_mtim.tv_sec * 1e9 + sj.st_mtim.tv_nsec >=
             sp.st_mtim.tv_sec * 1e9 + sp.st_mtim.tv_nsec);
  BOOST_TEST(std::fabs(backlash_x("set.json") - 6.0) < 0.5);
}

BOOST_AUTO_TEST_CASE(stale_temporaries_of_dead_runs_are_removed_live_ones_kept) {
  const pid_t child = fork();
  if (child == 0) _exit(0);
  waitpid(child, nullptr, 0);  // a pid that is dead
  const std::string dead = "stale.json.tmp." + std::to_string(child),
                    dead_png = "stale.png.tmp." + std::to_string(child);
  const std::string live = "stale.json.tmp." + std::to_string(getpid());
  const std::string other = "notes.doc.tmp." + std::to_string(child);  // not a circdiag file
  for (const auto& n : {dead, dead_png, live, other}) write(n, "partial");
  Outcome o = run("analyze run.csv --json stale.json");
  BOOST_TEST(o.exit_code == 0, o.err);
  BOOST_TEST(!exists(dead));
  BOOST_TEST(!exists(dead_png));
  BOOST_TEST(exists(live));
  BOOST_TEST(exists(other));
}

// ---- bounded resources -----------------------------------------------------------

BOOST_AUTO_TEST_CASE(simulate_refuses_a_test_above_the_sample_limit_before_it_runs) {
  Outcome o = run("simulate --radius 10000 --feed 0.001 -o big.csv");
  BOOST_TEST(o.exit_code == 2, o.err);
  BOOST_TEST(o.lines() == 1u);
  BOOST_TEST(!exists("big.csv"));
  // The same limit, lowered and raised, on a small test (6.5 k samples).
  BOOST_TEST(
      run("simulate --radius 10 --feed 2000 -o small.csv", "CIRCDIAG_MAX_SAMPLES=5000").exit_code ==
      2);
  BOOST_TEST(
      run("simulate --radius 10 --feed 2000 -o small.csv", "CIRCDIAG_MAX_SAMPLES=8000").exit_code ==
      0);
  Trajectory t;
  std::string err;
  BOOST_TEST(load_trajectory(path("small.csv"), t, err), err);
  BOOST_TEST(t.size() <= 8000u);
  BOOST_TEST(t.size() > 5000u);
}

BOOST_AUTO_TEST_CASE(analyze_refuses_a_file_above_the_sample_and_byte_limits) {
  Trajectory t;
  std::string err;
  BOOST_REQUIRE(load_trajectory(path("run.csv"), t, err));
  const std::size_t n = t.size();
  const std::string below = "CIRCDIAG_MAX_SAMPLES=" + std::to_string(n - 1);
  Outcome o = run("analyze run.csv", below);
  BOOST_TEST(o.exit_code == 2, o.err);
  BOOST_TEST(o.lines() == 1u);
  BOOST_TEST(run("analyze run.csv", "CIRCDIAG_MAX_SAMPLES=" + std::to_string(n)).exit_code == 0);
  // A 10 GB file (sparse) is refused from its size, before it is read: the
  // 60 s bound of run() would not let it be read, nor memory hold it.
  std::ofstream(path("huge.csv")).close();
  BOOST_REQUIRE(truncate(path("huge.csv").c_str(), 10LL << 30) == 0);
  o = run("analyze huge.csv");
  BOOST_TEST(o.exit_code == 2, o.err);
  BOOST_TEST(o.lines() == 1u);
  unlink(path("huge.csv").c_str());
}

BOOST_AUTO_TEST_CASE(image_refuses_a_huge_picture_from_its_header_and_a_filled_area) {
  write("huge.png", png_header_only(20000, 20000));
  Outcome o = run("image huge.png --radius 10 --scale 1");
  BOOST_TEST(o.exit_code == 2, o.err);
  BOOST_TEST(o.lines() == 1u);
  // The limit is the variable's: raised, the same header gets past it and is
  // refused later, as no picture (its pixel data is empty), still exit 2.
  o = run("image huge.png --radius 10 --scale 1", "CIRCDIAG_MAX_PIXELS=500000000");
  BOOST_TEST(o.exit_code == 2, o.err);
  BOOST_TEST(o.lines() == 1u);
  // A BMP's header is read the same way: 20 000 x 20 000 px refused before
  // OpenCV allocates 1.2 GB, naming the limit; a small BMP is a picture.
  std::string bmp = encode(cv::Mat(8, 8, CV_8UC3, cv::Scalar(255, 255, 255)), ".bmp");
  for (int at : {18, 22}) {  // width, height: little-endian int32
    const std::uint32_t n = 20000;
    for (int b = 0; b < 4; ++b) bmp[at + b] = static_cast<char>((n >> (8 * b)) & 0xff);
  }
  write("huge.bmp", bmp);
  o = run("image huge.bmp --radius 10 --scale 1");
  BOOST_TEST(o.exit_code == 2, o.err);
  BOOST_TEST(o.lines() == 1u);
  BOOST_TEST(o.err.find("CIRCDIAG_MAX_PIXELS") != std::string::npos, o.err);
  // A filled disc of 4000 px: its thinning would take minutes.
  cv::Mat disc(4000, 4000, CV_8UC3, cv::Scalar(255, 255, 255));
  cv::circle(disc, {2000, 2000}, 1800, cv::Scalar(0, 0, 0), cv::FILLED);
  write("disc.png", encode(disc));
  o = run("image disc.png --radius 10 --scale 1");
  BOOST_TEST(o.exit_code == 2, o.err);
  BOOST_TEST(o.lines() == 1u);
}

// ---- every bad input: exit 2, one line ----------------------------------------------

BOOST_AUTO_TEST_CASE(folders_fifos_devices_and_broken_pictures_are_exit_2_with_one_line) {
  mkdir(path("adir.csv").c_str(), 0755);
  mkfifo(path("silent.csv").c_str(), 0644);
  cv::Mat ring(300, 300, CV_8UC3, cv::Scalar(255, 255, 255));
  cv::circle(ring, {150, 150}, 100, cv::Scalar(0, 0, 255), 2);
  const std::string png = encode(ring);
  write("cut.png", png.substr(0, png.size() / 2));
  std::string damaged = png;
  damaged[damaged.size() / 2] = static_cast<char>(damaged[damaged.size() / 2] ^ 0x55);
  write("damaged.png", damaged);
  write("noend.png", png.substr(0, png.size() - 12));
  std::vector<unsigned char> jpg;
  cv::imencode(".jpg", ring, jpg);
  write("cut.jpg", std::string(jpg.begin(), jpg.begin() + static_cast<long>(jpg.size() / 2)));
  write("new\nline.csv", "t,x_cmd\n");
  const std::string cases[] = {"analyze adir.csv",
                               "analyze .",
                               "analyze silent.csv",
                               "analyze /dev/zero",
                               "analyze /dev/null",
                               "fit adir.csv --effects center",
                               "image adir.csv",
                               "image cut.png --radius 10 --scale 1",
                               "image damaged.png --radius 10 --scale 1",
                               "image noend.png --radius 10 --scale 1",
                               "image cut.jpg --radius 10 --scale 1",
                               "image silent.csv",
                               "analyze " + q("new\nline.csv"),
                               "analyze " + q("no\nsuch\nfile.csv"),
                               "analyze run.csv --json " + q("a\nb/c.json"),
                               "simulate --radius 10 --feed 2000 --seed -1 -o x.csv",
                               "analyze run.csv --json a.json --json b.json"};
  for (const std::string& c : cases) {
    Outcome o = run(c, "CIRCDIAG_PIPE_TIMEOUT_S=1");
    BOOST_TEST(o.exit_code == 2, c << ": exit " << o.exit_code << " " << o.err);
    BOOST_TEST(o.lines() == 1u, c << ": " << o.err);
    BOOST_TEST(o.err.find("libpng") == std::string::npos, c << ": " << o.err);
  }
}

BOOST_AUTO_TEST_CASE(time_in_milliseconds_is_refused) {
  Trajectory t;
  std::string err;
  BOOST_REQUIRE(load_trajectory(path("run.csv"), t, err));
  for (double& v : t.t_s) v *= 1000;  // the same capture, its time in ms
  BOOST_REQUIRE(write_trajectory_csv(path("ms.csv"), t, err));
  Outcome o = run("analyze ms.csv");
  BOOST_TEST(o.exit_code == 2, o.err);
  BOOST_TEST(o.lines() == 1u);
  Trajectory back;
  BOOST_TEST(!load_trajectory(path("ms.csv"), back, err));
  BOOST_TEST(back.size() == 0u);
  // Back in seconds: accepted.
  for (double& v : t.t_s) v *= 1e-3;
  BOOST_TEST(time_in_seconds(t, err));
}

BOOST_AUTO_TEST_CASE(bom_semicolons_tabs_and_pipes_give_the_same_result) {
  const std::string text = slurp("run.csv");
  auto replaced = [&](char from, char to) {
    std::string s = text;
    std::replace(s.begin(), s.end(), from, to);
    return s;
  };
  write("bom.csv", "\xEF\xBB\xBF" + text);
  write("semi.csv", replaced(',', ';'));
  write("tab.tsv", replaced(',', '\t'));
  // halsampler-like without a header, ';'-separated
  write("semi_noheader.csv", replaced(',', ';').substr(text.find('\n') + 1));
  BOOST_REQUIRE(run("analyze run.csv --json plain.json").exit_code == 0);
  const double g = json_number("plain.json", {"iso230_4", "G_bidirectional_um"}),
               b = backlash_x("plain.json");
  BOOST_REQUIRE(std::isfinite(g));
  for (const std::string f : {"bom.csv", "semi.csv", "tab.tsv", "semi_noheader.csv"}) {
    Outcome o = run("analyze " + f + " --json " + f + ".json");
    BOOST_TEST(o.exit_code == 0, f << ": " << o.err);
    BOOST_TEST(std::fabs(json_number(f + ".json", {"iso230_4", "G_bidirectional_um"}) - g) < 1e-6,
               f);
    BOOST_TEST(std::fabs(backlash_x(f + ".json") - b) < 1e-6, f);
  }
  // Decimal commas with ';': refused, one line.
  std::string eu = replaced(',', ';');
  std::replace(eu.begin(), eu.end(), '.', ',');
  write("eu.csv", eu);
  Outcome o = run("analyze eu.csv");
  BOOST_TEST(o.exit_code == 2);
  BOOST_TEST(o.lines() == 1u);
  // A FIFO with a writer is read as it comes.
  mkfifo(path("pipe.csv").c_str(), 0644);
  const std::string cmd = "cd " + kDir + " && { timeout 60 " + q(CIRCDIAG_BINARY) +
                          " analyze pipe.csv --json pipe.json > /dev/null 2> pipe.err & sleep 0.2; "
                          "cat run.csv > pipe.csv; wait $!; }";
  const int status = std::system(cmd.c_str());
  BOOST_TEST((WIFEXITED(status) && WEXITSTATUS(status) == 0), slurp("pipe.err"));
  BOOST_TEST(std::fabs(backlash_x("pipe.json") - b) < 1e-6);
}

// ---- the shared checks, in process ----------------------------------------------------

BOOST_AUTO_TEST_CASE(check_outputs_compares_files_not_names) {
  std::string err;
  write("in.csv", "x");
  BOOST_TEST(!check_outputs({path("in.csv")}, {path("in.csv")}, err));
  BOOST_TEST(!check_outputs({kDir + "/./in.csv"}, {path("in.csv")}, err));
  BOOST_TEST(!check_outputs({path("n1.json"), kDir + "//n1.json"}, {}, err));
  BOOST_TEST(check_outputs({path("n1.json"), path("n1.png"), ""}, {path("in.csv")}, err), err);
  BOOST_TEST(!check_outputs({"/dev/null"}, {}, err));
  std::string text;
  BOOST_TEST(!read_input_file(path("in.csv"), 0, text, err));
  BOOST_TEST(read_input_file(path("in.csv"), 1, text, err));
  BOOST_TEST(text.size() == 1u);
}
