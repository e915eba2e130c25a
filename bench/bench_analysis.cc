// make bench: latency of every analysis stage for a standard test, its
// scaling with the number of samples, and how close the fit is to the limit
// (a plain pass over the samples; NumPy's lstsq on the same design matrix,
// timed by scripts/bench). Prints figures; asserts nothing.
#include <fcntl.h>
#include <spawn.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <functional>
#include <string>
#include <vector>

#include "allocator.h"
#include "analysis.h"
#include "plot.h"
#include "recognition/classifiers.h"
#include "recognition/image.h"
#include "recognition/recognize.h"
#include "series.h"
#include "simulator.h"
#include "uncertainty.h"

using namespace circdiag;
using Clock = std::chrono::steady_clock;

namespace {

// The times of `repeats` runs of f, fastest first (ms).
std::vector<double> sorted_times_ms(int repeats, const std::function<void()>& f) {
  std::vector<double> t;
  for (int i = 0; i < repeats; ++i) {
    auto a = Clock::now();
    f();
    t.push_back(std::chrono::duration<double, std::milli>(Clock::now() - a).count());
  }
  std::sort(t.begin(), t.end());
  return t;
}

double median_ms(int repeats, const std::function<void()>& f) {
  const std::vector<double> t = sorted_times_ms(repeats, f);
  return t[t.size() / 2];
}

// Wall time of one whole `circdiag analyze CSV` process (spawn, load, analyse,
// print, exit), as the operator panel starts it on every refit; its output
// goes to /dev/null. -1 when it could not run or failed.
double analyze_process_ms(const std::string& csv) {
  const std::string binary = CIRCDIAG_BINARY;
  std::vector<std::string> args = {binary, "analyze", csv};
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, "/dev/null", O_WRONLY, 0);
  auto a = Clock::now();
  pid_t pid = 0;
  int rc = posix_spawn(&pid, binary.c_str(), &actions, nullptr, argv.data(), environ);
  int status = 0;
  if (rc == 0) waitpid(pid, &status, 0);
  double ms = std::chrono::duration<double, std::milli>(Clock::now() - a).count();
  posix_spawn_file_actions_destroy(&actions);
  return rc == 0 && WIFEXITED(status) && WEXITSTATUS(status) == 0 ? ms : -1;
}

long peak_rss_kb() {
  struct rusage u;
  getrusage(RUSAGE_SELF, &u);
  return u.ru_maxrss;
}

// The standard test's machine; arc_length_deg 0: the full circle with lead arcs.
Trajectory standard_test(double radius, double feed, double servo_hz, double arc_start_deg = 0,
                         double arc_length_deg = 0) {
  EffectValues v;
  std::string err;
  parse_effect_values("backlash_x=8,squareness=20,servo_mismatch=0.5,cyclic_y=2,cyclic_y.pitch_mm=10", v, err);
  SimOptions o;
  o.radius_mm = radius;
  o.feed_mm_min = feed;
  o.servo_hz = servo_hz;
  o.arc_start_deg = arc_start_deg;
  o.arc_length_deg = arc_length_deg;
  Trajectory t;
  simulate(o, v, t, err);
  return t;
}

}  // namespace

int main(int argc, char** argv) {
  tune_malloc_for_analysis();
  const std::string dir = argc > 1 ? argv[1] : ".";
  const int reps = 9;
  // --pipeline N: only run the standard test's whole pipeline N times (for perf record).
  if (argc > 3 && std::string(argv[2]) == "--pipeline") {
    Trajectory traj = standard_test(50, 1000, 1000);
    std::string csv = dir + "/bench_standard.csv", err;
    write_trajectory_csv(csv, traj, err);
    AnalysisOptions opt;
    const std::vector<double> times = sorted_times_ms(std::max(1, std::atoi(argv[3])), [&] {
      Trajectory loaded;
      AnalysisResult r;
      load_trajectory(csv, loaded, err);
      analyze(loaded, opt, r, err);
      write_plots(r, dir + "/bench_plot.png", err);
      std::string json = to_json(r);
    });
    std::printf("pipeline (load + analyze + plots + JSON): %.2f ms median, %.2f ms fastest of %zu\n",
                times[times.size() / 2], times.front(), times.size());
    return 0;
  }
  // --profile fit|analyze FEED N: only the default fit, or analyze with the
  // suggestions, of the 10 kHz test at FEED mm/min (377: 1 M rows), N times
  // (for perf record).
  if (argc > 5 && std::string(argv[2]) == "--profile") {
    const bool fit_only = std::string(argv[3]) == "fit";
    Trajectory traj = standard_test(50, std::atof(argv[4]), 10000);
    CircleTest test;
    std::string err;
    find_circle_test(traj, test, err);
    FitContext ctx{traj, test};
    std::vector<ModelTerm> def;
    bool all = false;
    parse_model_terms("default", def, all, err);
    AnalysisOptions opt;  // the default model with its suggestions
    AnalysisResult result;
    const std::vector<double> times = sorted_times_ms(std::max(1, std::atoi(argv[5])), [&] {
      if (fit_only)
        fit_model(ctx, def);
      else
        analyze(traj, opt, result, err);
    });
    const double median = times[times.size() / 2];
    std::printf("%s on %zu rows: %.2f ms median (%.1f ns/row), %.2f ms fastest of %zu\n",
                fit_only ? "default fit" : "analyze with suggestions", test.samples(), median,
                1e6 * median / static_cast<double>(test.samples()), times.front(), times.size());
    return 0;
  }
  double sink = 0;  // keeps the timed work from being optimised away
  double load[3] = {0, 0, 0};
  getloadavg(load, 3);
  std::printf("circdiag bench: %ld cores (the suggestions use up to 4 threads), median of %d runs; "
              "load average %.2f at the start\n\n",
              sysconf(_SC_NPROCESSORS_ONLN), reps, load[0]);

  Trajectory traj = standard_test(50, 1000, 1000);
  std::string csv = dir + "/bench_standard.csv", err;
  write_trajectory_csv(csv, traj, err);
  Trajectory loaded;
  CircleTest test;
  double t_load = median_ms(reps, [&] { load_trajectory(csv, loaded, err); });
  double t_runs = median_ms(reps, [&] { find_circle_test(loaded, test, err); });
  FitContext ctx{loaded, test};
  double t_iso = median_ms(reps, [&] { iso230_4(test); });
  std::vector<ModelTerm> def;
  bool all = false;
  parse_model_terms("default", def, all, err);
  FitResult fit;
  double t_fit = median_ms(reps, [&] { fit = fit_model(ctx, def); });
  // The uncertainties of the default model's values (algo/uncertainty.h), on a copy of the fit.
  add_term_significance(ctx, fit);
  double t_uncertainty = median_ms(reps, [&] {
    FitResult copy = fit;
    sink += add_uncertainties(ctx, copy).ok ? 1 : 0;
  });
  double t_noise = median_ms(reps, [&] { estimate_noise_floor_um(test); });
  AnalysisOptions opt_default;
  opt_default.suggestions = false;
  AnalysisResult r;
  double t_analyze_nosug = median_ms(reps, [&] { analyze(loaded, opt_default, r, err); });
  AnalysisOptions opt_sug;
  double t_analyze = median_ms(reps, [&] { analyze(loaded, opt_sug, r, err); });
  AnalysisOptions opt_all;
  opt_all.effects = "all";
  AnalysisResult ra;
  double t_all = median_ms(3, [&] { analyze(loaded, opt_all, ra, err); });
  // A 3-plane series of standard tests (R 50 mm, F 1000 mm/min: XY a full
  // circle, ZX and YZ 220° arcs from -20°; the default model), simulated
  // once, analysed alone and jointly (algo/series.h).
  std::vector<Trajectory> series_trajs(3);
  {
    const char* planes[3] = {"XY", "ZX", "YZ"};
    const EffectValues machine[3] = {
        {{"backlash_x", {{"um", 8}}}, {"backlash_y", {{"um", 5}}}, {"squareness", {{"urad", 20}}}},
        {{"backlash_z", {{"um", 10}}}, {"backlash_x", {{"um", 8}}}, {"squareness", {{"urad", -30}}}},
        {{"backlash_y", {{"um", 5}}}, {"backlash_z", {{"um", 10}}}, {"squareness", {{"urad", 40}}}}};
    for (int i = 0; i < 3; ++i) {
      SimOptions so;
      so.plane = planes[i];
      if (i > 0) {
        so.arc_start_deg = -20;
        so.arc_length_deg = 220;
      }
      so.seed = 40 + static_cast<std::uint32_t>(i);
      if (!simulate(so, machine[i], series_trajs[static_cast<std::size_t>(i)], err))
        std::fprintf(stderr, "series bench: %s\n", err.c_str());
    }
  }
  SeriesOptions series_options;
  series_options.analysis.suggestions = false;
  SeriesResult series_result;
  double t_series = median_ms(5, [&] {
    analyze_series(series_trajs, {"a", "b", "c"}, series_options, series_result, err);
  });
  // The ballbar's partial arc (220° from -20°) on the standard test's machine:
  // the same stages per sample as the full circle (issue 15: no slower per sample).
  Trajectory arc_traj = standard_test(50, 1000, 1000, -20, 220);
  CircleTest arc_test;
  find_circle_test(arc_traj, arc_test, err);
  FitContext arc_ctx{arc_traj, arc_test};
  double t_arc_fit = median_ms(reps, [&] { fit_model(arc_ctx, def); });
  AnalysisResult arc_result;
  double t_arc_analyze = median_ms(reps, [&] { analyze(arc_traj, opt_sug, arc_result, err); });
  RecognitionResult rec;
  double t_rec = median_ms(reps, [&] { recognize(loaded, test, "", rec, err); });
  recognition::RenderedCircle rendered;
  double t_render = median_ms(reps, [&] { recognition::render_error_circle(test, rendered, err); });
  recognition::ImageTrace image_trace;
  double t_skeleton = median_ms(reps, [&] { recognition::read_trace(rendered.image, recognition::TraceColour::red, image_trace, err); });
  recognition::FeatureVector image_features{};
  double t_image_features = median_ms(reps, [&] {
    recognition::features_from_image(image_trace, rendered.um_per_px, recognition::feature_settings(), image_features, nullptr, err);
  });
  recognition::RunFeatures sample_features;
  double t_features = median_ms(reps, [&] { recognition::features_from_test(test, sample_features, err); });
  recognition::Models models;
  double t_svm = -1, t_rbf = -1;
  if (recognition::load_models(default_model_dir(), models, err)) {
    int cls = 0;
    t_svm = median_ms(reps, [&] { cls += models.svm.predict(sample_features.cw); });
    t_rbf = median_ms(reps, [&] { sink += models.rbf.predict(sample_features.cw)[0]; });
    sink += cls;
  }
  double t_write_csv = median_ms(reps, [&] { write_trajectory_csv(dir + "/bench_written.csv", loaded, err); });
  std::string png = dir + "/bench_plot.png";
  double t_plot = median_ms(reps, [&] { write_plots(r, png, err); });
  std::string json;
  double t_json = median_ms(reps, [&] { json = to_json(r); });
  // One plain pass that reads every sample once.
  double t_pass = median_ms(reps, [&] {
    double acc = 0;
    for (std::size_t i = 0; i < test.samples(); ++i) acc += test.radial_dev_um[i] * test.cos_theta[i];
    sink += acc;
  });
  // The default model's design matrix, for NumPy (scripts/bench times lstsq on it).
  {
    Eigen::Index p = 0;
    for (const auto& e : fit.effects) p += find_effect(e.name)->columns();
    Eigen::MatrixXd a(static_cast<Eigen::Index>(test.samples()), p);
    Eigen::Index c = 0;
    for (const auto& e : fit.effects) {
      const Effect* ef = find_effect(e.name);
      ef->design(ctx, e.nonlinear, a.middleCols(c, ef->columns()));
      c += ef->columns();
    }
    std::ofstream f(dir + "/bench_design.f64", std::ios::binary);
    f.write(reinterpret_cast<const char*>(a.data()), static_cast<std::streamsize>(a.size() * sizeof(double)));
    f.write(reinterpret_cast<const char*>(test.radial_dev_um.data()),
            static_cast<std::streamsize>(test.samples() * sizeof(double)));
    std::ofstream(dir + "/bench_design.shape") << a.rows() << " " << a.cols() << "\n";
    Eigen::VectorXd b = Eigen::Map<const Eigen::VectorXd>(test.radial_dev_um.data(), a.rows());
    double t_qr = median_ms(reps, [&] { Eigen::VectorXd x = a.colPivHouseholderQr().solve(b); sink += x(0); });
    std::printf("%-44s %10.2f ms\n", "linear solve of the default design (QR)", t_qr);
  }
  std::ofstream(dir + "/bench_fit_ms") << t_fit << "\n";
  std::printf("standard test: R 50 mm, F 1000 mm/min, both directions, 1 kHz: %zu samples (%zu in the runs)\n",
              loaded.size(), test.samples());
  std::printf("%-44s %10.2f ms\n", "load CSV", t_load);
  std::printf("%-44s %10.2f ms\n", "run detection", t_runs);
  std::printf("%-44s %10.2f ms\n", "ISO 230-4", t_iso);
  std::printf("%-44s %10.2f ms\n", "noise floor", t_noise);
  std::printf("%-44s %10.2f ms   (target < 5 ms)\n", "fit, default model", t_fit);
  std::printf("%-44s %10.2f ms   (in analyze, beside the fit)\n", "uncertainties (params_u), default model", t_uncertainty);
  std::printf("%-44s %10.2f ms\n", "analyze, default model, no suggestions", t_analyze_nosug);
  std::printf("%-44s %10.2f ms\n", "analyze, default model + suggestions", t_analyze);
  std::printf("%-44s %10.2f ms\n", "analyze, --effects all (guard, suggestions)", t_all);
  {
    const double full_rows = static_cast<double>(test.samples()), arc_rows = static_cast<double>(arc_test.samples());
    std::printf("partial arc, 220 deg from -20 deg (the same machine): %zu rows (the circle %zu)\n",
                arc_test.samples(), test.samples());
    std::printf("%-44s %10.2f ms   (%.1f ns/row; the circle %.1f ns/row)\n", "  fit, default model", t_arc_fit,
                1e6 * t_arc_fit / arc_rows, 1e6 * t_fit / full_rows);
    std::printf("%-44s %10.2f ms   (%.1f ns/row; the circle %.1f ns/row; target: no more per row)\n",
                "  analyze, default model + suggestions", t_arc_analyze, 1e6 * t_arc_analyze / arc_rows,
                1e6 * t_analyze / full_rows);
  }
  std::printf("%-44s %10.2f ms   (target <= 150 ms; %zu rows)\n", "series XY, ZX/YZ arcs (each + joint fit)",
              t_series, series_result.rows);
  std::printf("%-44s %10.2f ms   %s\n", "recognition in analyze (sample features, SVM, RBF)", t_rec,
              rec.present ? "" : ("(not available: " + err + ")").c_str());
  std::printf("%-44s %10.2f ms\n", "  image render (error circle)", t_render);
  std::printf("%-44s %10.2f ms\n", "  image pre-processing and skeleton", t_skeleton);
  std::printf("%-44s %10.2f ms\n", "  features from the image", t_image_features);
  std::printf("%-44s %10.2f ms\n", "  features from the samples (both runs)", t_features);
  std::printf("%-44s %10.3f ms\n", "  SVM prediction (one run's 32 features)", t_svm);
  std::printf("%-44s %10.3f ms\n", "  RBF network prediction", t_rbf);
  std::printf("%-44s %10.2f ms\n", "plots (PNG)", t_plot);
  std::printf("%-44s %10.2f ms\n", "JSON", t_json);
  // analyze includes the recognition: it is not counted twice.
  double total = t_load + t_analyze + t_plot + t_json;
  std::printf("%-44s %10.2f ms   (target < 50 ms)\n", "total (load + analyze + plots + JSON)", total);
  std::printf("%-44s %10.2f ms   (circle_diag keeps the capture before analysing it)\n", "write the capture CSV",
              t_write_csv);
  std::printf("%-44s %10.3f ms   fit / pass = %.0f\n", "one plain pass over the samples", t_pass, t_fit / t_pass);
  std::printf("peak memory after the standard test: %ld MB\n", peak_rss_kb() / 1024);
  {
    std::vector<double> t;
    for (int i = 0; i < 9; ++i) t.push_back(analyze_process_ms(csv));
    std::sort(t.begin(), t.end());
    if (t.front() < 0)
      std::printf("%-44s     failed (%s)\n", "circdiag analyze process", CIRCDIAG_BINARY);
    else
      std::printf("%-44s %10.2f ms   (wall, median of 9, fastest %.2f ms; target <= 60 ms)\n",
                  "circdiag analyze process (standard test)", t[4], t[0]);
  }
  std::printf("\n");

  std::printf("scaling (R 50 mm, default model + suggestions; ~10 k samples in the runs at 1 kHz, ~100 k, ~1 M and ~3 M at 10 kHz; beyond 1 M the data no longer fit any cache)\n"
              "%10s %10s %6s %8s %10s %11s %13s %13s %8s\n",
              "samples", "in runs", "kHz", "F", "fit ms", "analyze ms", "fit ns/row", "all ns/row", "peak MB");
  struct Size { double feed, servo_hz; };
  for (Size size : {Size{3770, 1000}, Size{3770, 10000}, Size{377, 10000}, Size{125.7, 10000}}) {
    Trajectory t = standard_test(50, size.feed, size.servo_hz);
    AnalysisResult rr;
    CircleTest ct;
    find_circle_test(t, ct, err);
    FitContext c2{t, ct};
    const int runs = 3;  // the same at every size: the median of warm runs
    double tf = median_ms(runs, [&] { fit_model(c2, def); });
    double ta = median_ms(runs, [&] { analyze(t, opt_sug, rr, err); });
    const double rows = static_cast<double>(ct.samples());
    std::printf("%10zu %10zu %6.0f %8.0f %10.2f %11.2f %13.1f %13.1f %8ld\n", t.size(), ct.samples(),
                size.servo_hz / 1000, size.feed, tf, ta, 1e6 * tf / rows, 1e6 * ta / rows, peak_rss_kb() / 1024);
  }
  return sink == 12345 ? 1 : 0;
}
