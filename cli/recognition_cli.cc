// circdiag train / evaluate (image: cli/image_cli.cc): the paper's graphic recognition
// (algo/recognition/). Exit 0 on success, 2 on bad input with one line on
// stderr, 1 on an internal error.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <random>
#include <string>
#include <vector>

#include "args.h"
#include "circle_test.h"
#include "commands.h"
#include "file_safety.h"
#include "recognition/classifiers.h"
#include "recognition/evaluation.h"
#include "recognition/features.h"
#include "recognition/recognize.h"
#include "recognition/training.h"
#include "recognition_common.h"
#include "trajectory.h"

namespace circdiag::cli {

namespace {

using namespace circdiag::recognition;
using namespace recognition_verbs;

// ---- evaluate parts -----------------------------------------------------------

bool table_for(const char* title, const Machine& m, std::string& error) {
  Trajectory traj;
  CircleTest test;
  if (!simulate_machine(m, traj, test, error)) return false;
  ErrorTrace trace;
  if (!trace_from_run(test, static_cast<std::size_t>(find_run(test, Direction::cw)), trace, error)) return false;
  FeatureVector f;
  FeatureDetail d;
  if (!features_from_trace(trace, feature_settings(), f, &d, error)) return false;
  out("\n%s\n  machine: %s (cw run, sample path)\n", title, m.describe().c_str());
  print_feature_matrix("", f, &d);
  return true;
}

void print_confusion(const SvmScore& s) {
  out("  confusion (rows: truth, columns: SVM answer)\n  %-15s", "");
  for (int k = 0; k < kClassCount; ++k) out(" %9.9s", class_names()[k].c_str());
  out("\n");
  for (int t = 0; t < kClassCount; ++t) {
    out("  %-15s", class_names()[t].c_str());
    for (int k = 0; k < kClassCount; ++k) out(" %9d", s.confusion[t][k]);
    out("\n");
  }
}

void print_multilabel(const MultiLabelScore& s) {
  out("  %-15s %9s %9s\n", "output", "precision", "recall");
  for (int k = 0; k < kClassCount; ++k)
    out("  %-15s %9.3f %9.3f\n", class_names()[k].c_str(), s.precision(k), s.recall(k));
  out("  exact match (all five outputs right): %d / %d = %.1f %%\n", s.exact, s.cases, 100 * s.exact_rate());
  out("  by number of errors:");
  for (int c = 1; c <= 4; ++c)
    if (s.cases_by_count[c])
      out("  %d: %.1f %% (%d)", c, 100.0 * s.exact_by_count[c] / s.cases_by_count[c], s.cases_by_count[c]);
  out("\n");
}

// The SVM with its reject option on single-error machines: forced accuracy,
// how many it rejects, accuracy of what it answers.
struct RejectScore {
  int cases = 0, forced_right = 0, rejected = 0, answered_right = 0;
};
RejectScore score_reject(const SvmModel& svm, const MachineSet& singles) {
  RejectScore r;
  std::vector<int> truth = singles.single_labels();
  for (std::size_t i = 0; i < singles.features.size(); ++i) {
    if (truth[i] < 0) continue;
    SvmAnswer a = svm.answer(singles.features[i]);
    ++r.cases;
    r.forced_right += svm.predict(singles.features[i].cw) == truth[i];
    if (a.answer < 0)
      ++r.rejected;
    else
      r.answered_right += a.answer == truth[i];
  }
  return r;
}

void print_reject_row(const char* label, const RejectScore& r) {
  const int answered = r.cases - r.rejected;
  out("  %-34s %9.2f%% %9.2f%% %12.2f%%\n", label, 100.0 * r.forced_right / std::max(r.cases, 1),
      100.0 * r.rejected / std::max(r.cases, 1), 100.0 * r.answered_right / std::max(answered, 1));
}

// The corner threshold experiment: Δt = k·std(d) for several k.
bool corner_sweep(int threads, std::string& error) {
  out("\n== Corner threshold rule: delta_t = k * std(d), k by experiment ==\n");
  out("  200 single-error machines (SVM 5-fold CV accuracy), RBF trained on them + 300 composites,\n"
      "  exact match on 200 other composites; features of the cw run\n");
  MachineSet singles, comp_train, comp_test;
  const MachineRanges wide = MachineRanges::widened();
  if (!featurize(single_error_machines(5101, 40, wide), singles, error, threads, true) ||
      !featurize(composite_machines(5102, 300, wide), comp_train, error, threads, true) ||
      !featurize(composite_machines(5103, 200, wide), comp_test, error, threads, true))
    return false;
  out("  %5s %12s %8s %8s %14s\n", "k", "SVM CV acc", "C", "gamma", "RBF exact");
  for (double k : {0.5, 1.0, 1.5, 2.0, 2.5, 3.0}) {
    FeatureSettings fs;
    fs.corner_k = k;
    auto feats = [&](MachineSet& s) {
      for (std::size_t i = 0; i < s.cw_traces.size(); ++i) features_from_trace(s.cw_traces[i], fs, s.features[i].cw, nullptr, error);
    };
    feats(singles);
    feats(comp_train);
    feats(comp_test);
    SvmModel svm;
    SvmTrainOptions so;
    so.seed = 5104;
    if (!train_svm(singles.cw(), singles.single_labels(), so, svm, error)) return false;
    std::vector<FeatureVector> x = singles.cw(), xc = comp_train.cw();
    std::vector<ClassSet> y = singles.truths(), yc = comp_train.truths();
    x.insert(x.end(), xc.begin(), xc.end());
    y.insert(y.end(), yc.begin(), yc.end());
    RbfNetwork rbf;
    RbfTrainOptions ro;
    ro.seed = 5105;
    if (!train_rbf(x, y, ro, rbf, error)) return false;
    MultiLabelScore ms = score_rbf(rbf, comp_test);
    out("  %5.1f %11.1f%% %8g %8g %13.1f%%%s\n", k, 100 * svm.cv_accuracy, svm.c, svm.gamma, 100 * ms.exact_rate(),
        std::fabs(k - feature_settings().corner_k) < 1e-9 ? "   <- built in" : "");
  }
  // The RBF network's own settings on the same machines (built-in corner rule).
  for (auto* set : {&singles, &comp_train, &comp_test})
    for (std::size_t i = 0; i < set->cw_traces.size(); ++i)
      features_from_trace(set->cw_traces[i], feature_settings(), set->features[i].cw, nullptr, error);
  std::vector<FeatureVector> x = singles.cw(), xc = comp_train.cw();
  std::vector<ClassSet> y = singles.truths(), yc = comp_train.truths();
  x.insert(x.end(), xc.begin(), xc.end());
  y.insert(y.end(), yc.begin(), yc.end());
  out("\n  RBF network settings (same machines): exact match on the 200 held-out composites, "
      "training MSE\n");
  out("  %8s %8s %10s %10s\n", "centres", "spread", "exact", "train MSE");
  const RbfTrainOptions shipped_rbf = TrainingSettings{}.rbf;
  for (int h : {15, 30, 60, 120, 240})
    for (double spread : {0.9, 3.0, 6.0}) {
      RbfNetwork rbf;
      RbfTrainOptions ro;
      ro.seed = 5105;
      ro.hidden_units = h;
      ro.spread = spread;
      if (!train_rbf(x, y, ro, rbf, error)) return false;
      out("  %8d %8.1f %9.1f%% %10.4f%s\n", h, spread, 100 * score_rbf(rbf, comp_test).exact_rate(),
          rbf.train_mse,
          h == 15 && spread == 0.9 ? "   <- the paper's (--config paper)"
          : h == shipped_rbf.hidden_units && spread == shipped_rbf.spread
              ? "   <- default (best held-out)"
              : "");
    }
  return true;
}

}  // namespace

// ---- train ----------------------------------------------------------------------

int cmd_train(const std::vector<std::string>& raw) {
  const std::string verb = "train";
  TrainCommand c;
  std::string error;
  if (!parse_train(raw, c, error)) return bad(verb, error);
  TrainingSettings s = c.config == "paper" ? TrainingSettings::paper() : TrainingSettings{};
  if (c.rbf_centres > 0) s.rbf.hidden_units = c.rbf_centres;
  if (c.rbf_spread > 0) s.rbf.spread = c.rbf_spread;
  if (c.per_class > 0) s.svm_machines_per_class = c.per_class;
  if (c.composites >= 0) s.rbf_composite_machines = c.composites;
  if (c.threads > 0) s.threads = c.threads;
  if (c.calibration > 0) {
    s.calibration_per_class = c.calibration;
    s.calibration_composites = 3 * c.calibration;
  }
  s.novelty_centres_per_class =
      std::min(s.novelty_centres_per_class, std::max(1, s.svm_machines_per_class / 4));
  const int rbf_samples = kClassCount * s.svm_machines_per_class + s.rbf_composite_machines;
  if (rbf_samples < s.rbf.hidden_units)
    return bad(verb, std::to_string(s.rbf.hidden_units) +
                         " RBF centres need at least as many training machines (" +
                         std::to_string(rbf_samples) +
                         " asked); raise --per-class/--composites or lower --rbf-centres");
  const std::string dir = c.out_dir.empty() ? default_model_dir() : c.out_dir;

  out("circdiag train: SVM and RBF network on simulated machines\n");
  out("  features: %s\n  feature hash: %s\n", feature_definition().c_str(), short_hash(feature_definition()).c_str());
  out("  settings: %s\n", s.describe().c_str());
  Models models;
  TrainingReport report;
  if (!train_models(s, models, report, error)) return internal(verb, error);
  out("  SVM: C-SVC, RBF kernel, one-vs-one over 5 classes; %d-fold CV chose C = %g, gamma = %g "
      "(CV accuracy %.1f %%), %d support vectors\n",
      s.svm.folds, models.svm.c, models.svm.gamma, 100 * models.svm.cv_accuracy,
      models.svm.svm->getSupportVectors().rows);
  out("  RBF: %d k-means centres, spread %g, training MSE %.4f (goal %g: %s)\n",
      static_cast<int>(models.rbf.centres.rows()), s.rbf.spread, models.rbf.train_mse,
      s.rbf.goal_mse, models.rbf.goal_reached ? "reached" : "not reached");
  if (!save_models(dir, models, error)) return bad(verb, error);
  out("  wrote %s/%s and %s/%s\n", dir.c_str(), kSvmFileName, dir.c_str(), kRbfFileName);
  out("  time: %.1f s for %d machines (simulation and features %.1f s, SVM grid search %.1f s, RBF %.2f s)\n",
      report.total_s, report.machines, report.simulate_s, report.svm_s, report.rbf_s);
  out("train_seconds: %.2f\n", report.total_s);
  return 0;
}

// ---- evaluate ---------------------------------------------------------------------

int cmd_evaluate(const std::vector<std::string>& raw) {
  const std::string verb = "evaluate";
  EvaluateCommand c;
  std::string error;
  if (!parse_evaluate(raw, c, error)) return bad(verb, error);
  const int cases = c.cases, physical = c.physical, threads = c.threads;
  const std::string dir = c.models.empty() ? default_model_dir() : c.models;
  Models models;
  if (!load_models(dir, models, error)) return bad(verb, error);
  auto t0 = std::chrono::steady_clock::now();

  out("circdiag evaluate: the paper's experiments on simulated machines\n");
  out("  models: %s (feature hash %s)\n  features: %s\n", dir.c_str(), short_hash(feature_definition()).c_str(),
      feature_definition().c_str());
  out("  SVM C = %g, gamma = %g; RBF %d centres, training MSE %.4f\n", models.svm.c, models.svm.gamma,
      static_cast<int>(models.rbf.centres.rows()), models.rbf.train_mse);

  // Tables 1 and 2.
  out("\n== Tables 1 and 2: feature matrices (R 150 mm, F 3000 mm/min as the paper's test) ==");
  if (!table_for("Table 1 like: backlash", sample_machine("table1"), error) ||
      !table_for("Table 2 like: reversal spike", sample_machine("table2"), error))
    return internal(verb, error);

  if (!c.no_sweep && !corner_sweep(threads, error)) return internal(verb, error);

  // The paper's SVM experiment: 15 samples, 67 % train / 33 % test.
  out("\n== SVM, the paper's experiment: 15 samples (3 per class, R 150 mm, F 3000 mm/min), 10 train / 5 test ==\n");
  {
    // As the paper's samples: one test set-up (R 150 mm, F 3000 mm/min), random error sizes.
    MachineRanges paper;
    paper.radius_min_mm = paper.radius_max_mm = 150;
    paper.feed_min_mm_min = paper.feed_max_mm_min = 3000;
    MachineSet s15;
    if (!featurize(single_error_machines(6101, 3, paper), s15, error, threads)) return internal(verb, error);
    std::vector<FeatureVector> tx, vx;
    std::vector<int> ty, vy, labels = s15.single_labels();
    std::vector<std::size_t> test_index;
    for (std::size_t i = 0; i < labels.size(); ++i) {
      if (i / kClassCount == 2) {  // the third sample of each class is the test one
        vx.push_back(s15.features[i].cw);
        vy.push_back(labels[i]);
        test_index.push_back(i);
      } else {
        tx.push_back(s15.features[i].cw);
        ty.push_back(labels[i]);
      }
    }
    // Hyper-parameters by 2-fold cross-validation on the 10 training samples.
    SvmModel svm15;
    SvmTrainOptions o15;
    o15.folds = 2;
    o15.seed = 6102;
    if (!train_svm(tx, ty, o15, svm15, error)) return internal(verb, error);
    int right = 0, right_full = 0;
    for (std::size_t i = 0; i < vx.size(); ++i) {
      int c = svm15.predict(vx[i]);
      right_full += models.svm.predict(vx[i]) == vy[i];
      right += c == vy[i];
      out("  test %zu: %-15s -> %-15s %s\n", i + 1, class_names()[vy[i]].c_str(),
          c >= 0 && c < kClassCount ? class_names()[c].c_str() : "?", s15.machines[test_index[i]].describe().c_str());
    }
    out("  accuracy %d / %zu = %.0f %% (C = %g, gamma = %g by 2-fold CV on the 10, CV accuracy %.0f %%)\n", right,
        vx.size(), 100.0 * right / vx.size(), svm15.c, svm15.gamma, 100 * svm15.cv_accuracy);
    out("  the trained model (%d machines per class) on the same 5: %d / %zu\n", TrainingSettings{}.svm_machines_per_class,
        right_full, vx.size());
  }

  // Held-out single-error machines.
  MachineSet singles;
  int per_class = std::max(1, cases / kClassCount);
  if (!featurize(single_error_machines(kHeldOutSingleSeed, per_class, MachineRanges::widened()),
                 singles, error, threads))
    return internal(verb, error);
  SvmScore ss = score_svm(models.svm, singles);
  out("\n== SVM on %d held-out single-error machines (seed %u) ==\n", ss.cases, kHeldOutSingleSeed);
  out("  accuracy %d / %d = %.2f %%\n", ss.correct, ss.cases, 100 * ss.accuracy());
  print_confusion(ss);
  {
    // The same machines through the RBF network (a single error each).
    MultiLabelScore rs = score_rbf(models.rbf, singles);
    out("  RBF network on the same machines: exact match %.1f %%\n", 100 * rs.exact_rate());
  }

  // Held-out composite machines.
  MachineSet composites;
  if (!featurize(composite_machines(kHeldOutCompositeSeed, cases, MachineRanges::widened()),
                 composites, error, threads))
    return internal(verb, error);
  out("\n== RBF network on %zu held-out composite machines (1-4 errors, seed %u), outputs >= %.1f ==\n",
      composites.machines.size(), kHeldOutCompositeSeed, kRbfThreshold);
  print_multilabel(score_rbf(models.rbf, composites));

  // The paper's configuration, trained here (same seeds), on the same machines.
  {
    Models paper;
    TrainingReport report;
    TrainingSettings ps = TrainingSettings::paper();
    ps.threads = threads;
    if (!train_models(ps, paper, report, error)) return internal(verb, error);
    MachineSet singles_paper;
    if (!featurize(single_error_machines(kHeldOutSingleSeed, per_class, MachineRanges::paper()),
                   singles_paper, error, threads))
      return internal(verb, error);
    out("\n== The shipped models (widened ranges, RBF %d/%g) vs the paper's configuration (paper "
        "ranges, RBF 15/0.9; "
        "trained here in %.0f s) ==\n",
        static_cast<int>(models.rbf.centres.rows()), TrainingSettings{}.rbf.spread, report.total_s);
    out("  SVM on %d held-out single-error machines; reject option: confidence < %.3f is "
        "\"unknown\"\n",
        ss.cases, models.svm.calibration.alpha);
    out("  %-34s %10s %10s %13s\n", "models / held-out machines", "forced", "rejected",
        "answered ok");
    print_reject_row("shipped / widened ranges", score_reject(models.svm, singles));
    print_reject_row("paper's / widened ranges", score_reject(paper.svm, singles));
    print_reject_row("shipped / paper's ranges", score_reject(models.svm, singles_paper));
    print_reject_row("paper's / paper's ranges", score_reject(paper.svm, singles_paper));
    MultiLabelScore ms = score_rbf(models.rbf, composites), mp = score_rbf(paper.rbf, composites);
    int rej_s = 0, rej_p = 0;
    for (const RunFeatures& f : composites.features) {
      rej_s += models.rbf.confidence(f.cw) < models.rbf.calibration.alpha;
      rej_p += paper.rbf.confidence(f.cw) < paper.rbf.calibration.alpha;
    }
    out("  RBF on the %d widened composites: exact match shipped %.1f %% (rejected %.1f %%), "
        "paper's %.1f %% "
        "(rejected %.1f %%)\n",
        ms.cases, 100 * ms.exact_rate(), 100.0 * rej_s / std::max(ms.cases, 1),
        100 * mp.exact_rate(), 100.0 * rej_p / std::max(mp.cases, 1));
    // As analyze reports it: `detected` is empty when either classifier says "unknown".
    MultiLabelScore as_analyze;
    int svm_unknown = 0;
    for (std::size_t i = 0; i < composites.features.size(); ++i) {
      const RunFeatures& f = composites.features[i];
      const bool svm_rejects = models.svm.answer(f).answer < 0;
      svm_unknown += svm_rejects;
      const bool known =
          !svm_rejects && models.rbf.confidence(f.cw) >= models.rbf.calibration.alpha;
      as_analyze.add(composites.machines[i].truth,
                     known ? rbf_detected(models.rbf.predict(f.cw)) : ClassSet{});
    }
    out("  the SVM says \"unknown\" on %.1f %% of these composites (they are not one of its single "
        "errors); "
        "exact match of analyze's `detected` (empty then) %.1f %%\n",
        100.0 * svm_unknown / std::max(ms.cases, 1), 100 * as_analyze.exact_rate());
  }

  // Machines with an error outside the five classes.
  out("\n== \"unknown\": machines with an error outside the five classes (R 150 mm, F 3000 mm/min, "
      "noise 0.2 um) ==\n");
  out("  %-38s %-15s %8s %9s %10s %9s  %s\n", "machine", "SVM nearest", "margin", "distance",
      "SVM conf", "RBF conf", "answer");
  for (const NamedMachine& nm : unknown_machines()) {
    RunFeatures f;
    if (!machine_features(nm.machine, f, error)) return internal(verb, error);
    SvmAnswer a = models.svm.answer(f);
    double rc = models.rbf.confidence(f.cw);
    out("  %-38s %-15s %8.3f %9.2f %10.4f %9.4f  %s\n", nm.name.c_str(),
        class_names()[a.best].c_str(), a.margin, a.distance, a.confidence, rc,
        a.answer < 0
            ? "unknown"
            : (class_names()[a.answer] + (rc < models.rbf.calibration.alpha ? ", RBF unknown" : ""))
                  .c_str());
  }

  // Table 4 like.
  out("\n== Table 4 like: six mixed machines (R 150 mm, F 3000 mm/min, noise 0.2 um) ==\n");
  const std::vector<std::string> six = {"s1", "s2", "s3", "s4", "s5", "s6"};
  std::vector<Machine> six_m;
  std::vector<std::array<double, kClassCount>> six_y;
  std::vector<int> six_svm;
  std::vector<PhysicalAnswer> six_phys(six.size());
  std::vector<bool> six_phys_ok(six.size(), false);
  for (std::size_t i = 0; i < six.size(); ++i) {
    Machine m = sample_machine(six[i]);
    RunFeatures f;
    if (!machine_features(m, f, error)) return internal(verb, error);
    six_y.push_back(models.rbf.predict(f.cw));
    six_svm.push_back(models.svm.answer(f).answer);  // -1: "unknown"
    std::string perr;
    six_phys_ok[i] = physical_answer(m, six_phys[i], perr);
    six_m.push_back(m);
  }
  out("  %-15s", "output");
  for (const auto& s : six) out(" %8s", s.c_str());
  out("\n");
  for (int k = 0; k < kClassCount; ++k) {
    out("  %-15s", class_names()[k].c_str());
    for (const auto& y : six_y) out(" %8.4f", y[k]);
    out("\n");
  }
  for (std::size_t i = 0; i < six.size(); ++i) {
    std::string truth = class_list(six_m[i].truth);
    if (!six_m[i].extra_effects.empty()) truth += " + " + six_m[i].extra_effects + " (never trained on)";
    ClassSet det = rbf_detected(six_y[i]);
    bool right = det == six_m[i].truth && six_m[i].extra_effects.empty();
    out("  %s: truth %s\n      RBF detected %s%s; SVM %s\n", six[i].c_str(), truth.c_str(),
        class_list(det).c_str(), right ? " (right)" : " (wrong)",
        six_svm[i] >= 0 ? class_names()[six_svm[i]].c_str() : "unknown");
    if (six_phys_ok[i])
      out("      physical model (--effects all): %s%s%s%s\n", class_list(six_phys[i].detected).c_str(),
          six_phys[i].other_effects.empty() ? "" : " + ", six_phys[i].other_effects.c_str(),
          six_phys[i].unexplained ? "; says part of the residual is unexplained" : "");
  }

  // Side by side with the physical model.
  if (physical > 0) {
    out("\n== Recognition vs the physical model (analyze --effects all) on the first %d held-out machines of each set ==\n",
        physical);
    int n1 = 0, svm_right = 0, phys_right = 0, phys_exact1 = 0, n2 = 0;
    MultiLabelScore rbf_c, phys_c;
    for (std::size_t i = 0; i < singles.machines.size() && n1 < physical; ++i) {
      PhysicalAnswer pa;
      if (!physical_answer(singles.machines[i], pa, error)) return internal(verb, error);
      int truth = singles.single_labels()[i];
      ++n1;
      svm_right += models.svm.predict(singles.features[i].cw) == truth;
      phys_right += pa.main_class == truth;
      phys_exact1 += pa.detected == singles.machines[i].truth;
    }
    for (std::size_t i = 0; i < composites.machines.size() && n2 < physical; ++i) {
      PhysicalAnswer pa;
      if (!physical_answer(composites.machines[i], pa, error)) return internal(verb, error);
      ++n2;
      rbf_c.add(composites.machines[i].truth, rbf_detected(models.rbf.predict(composites.features[i].cw)));
      phys_c.add(composites.machines[i].truth, pa.detected);
    }
    out("  single-error machines (%d): SVM class right %.1f %%; physical model's largest effect right %.1f %%, "
        "its kept effects exactly the one error %.1f %%\n",
        n1, 100.0 * svm_right / std::max(n1, 1), 100.0 * phys_right / std::max(n1, 1),
        100.0 * phys_exact1 / std::max(n1, 1));
    out("  composite machines (%d): exact match RBF %.1f %%, physical model %.1f %%\n", n2, 100 * rbf_c.exact_rate(),
        100 * phys_c.exact_rate());
    out("  %-15s %11s %11s %11s %11s\n", "", "RBF prec", "RBF recall", "phys prec", "phys recall");
    for (int k = 0; k < kClassCount; ++k)
      out("  %-15s %11.3f %11.3f %11.3f %11.3f\n", class_names()[k].c_str(), rbf_c.precision(k), rbf_c.recall(k),
          phys_c.precision(k), phys_c.recall(k));
  }
  out("\nevaluate_seconds: %.1f\n", seconds_since(t0));
  return 0;
}

}  // namespace circdiag::cli
