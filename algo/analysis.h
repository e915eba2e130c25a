// The whole analysis of one circle test: runs, ISO 230-4 figures, the fit of
// the chosen model, the residual by sector, suggestions of missing effects,
// the unexplained-residual verdict, and the JSON of DESIGN.md.
#pragma once
#include <array>
#include <optional>
#include <string>
#include <vector>

#include "arc_coverage.h"
#include "circle_test.h"
#include "fit.h"
#include "recognition/result.h"
#include "trajectory.h"

namespace circdiag {

struct IsoRun {
  double G_um = 0, F_max_um = 0, F_min_um = 0;
};
struct Iso230 {
  IsoRun ccw, cw;
  double G_bidirectional_um = 0, H_um = 0;
  bool partial = false;  // over a partial arc, not the full circle ISO 230-4 asks for
};

// ISO 230-4: circular deviation G per run (about its own least-squares
// centre), radial deviation F max/min (from the nominal radius about that
// centre), bidirectional G and hysteresis H (about the common centre).
Iso230 iso230_4(const CircleTest& test);

constexpr int kSectors = 16;
struct SectorResidual {
  std::array<double, kSectors> ccw_rms_um{}, cw_rms_um{};      // RMS by sector
  std::array<double, kSectors> ccw_mean_um{}, cw_mean_um{};    // mean by sector
};
// 16 sectors of 22.5°, counter-clockwise from +X (sector k spans k*22.5°..).
SectorResidual residual_by_sector(const CircleTest& test, const Eigen::VectorXd& residual_um);

struct Suggestion {
  FittedEffect effect;
  double residual_rms_um = 0;   // of the model with this effect added
  double explains_um = 0;       // sqrt(before^2 - after^2)
};

struct Unexplained {
  bool present = false;
  std::vector<int> sectors;            // sector indices where the residual lives
  std::vector<double> sector_deg;      // their centre angles
  std::string where;                   // "model fails at 45°/225°, the same in both directions"
  std::string note;
};

struct Tolerances {
  double circularity_um = 20;          // bidirectional G
  double residual_rms_um = -1;         // < 0: not checked
  std::map<std::string, double> effect_max;  // by effect name: |first param| limit
};

struct AnalysisOptions {
  std::string effects = "default";     // --effects
  bool suggestions = true;
  int threads = 0;  // for the suggestions; 0: the machine's cores, at most 4
  Tolerances tolerances;
  // The recognition models' folder ([CIRCDIAG]MODELS); "": default_model_dir()
  // (algo/recognition/recognize.h).
  std::string models_dir;
};

struct Verdict {
  bool ok = true;
  std::vector<std::string> reasons;
};

// Why an analysis failed (for fault codes; the message says it for people).
enum class AnalysisFailure { none, bad_model, not_a_circle_test, incomplete_test, fit_failed };

struct AnalysisResult {
  CircleTest test;
  // JSON test.machine / test.time: the capture's `# machine:` / `# time:`
  // (circle_diag: [CIRCDIAG]MACHINE_NAME and its clock); "" leaves them out.
  std::string machine, time_utc;
  Iso230 iso;
  std::vector<ModelTerm> model_terms;
  FitResult fit;
  double measured_rms_um = 0;   // about the least-squares circle (centre and radius removed)
  double noise_floor_um = 0;
  SectorResidual sectors;
  std::string where;            // where the residual of the model lives
  std::vector<Suggestion> suggestions;
  Unexplained unexplained;
  RecognitionResult recognition;  // filled by algo/recognition when present
  // Why there is no recognition block (JSON recognition_skipped): the
  // arc does not cover the paper's 16 sectors. "" for a full circle.
  std::string recognition_skipped;
  Verdict verdict;
  std::vector<std::string> dropped;  // with `all`: effects left out as not significant
  std::vector<NotIdentifiable> not_identifiable;  // what the test's arc cannot see (left out of the model)
  AnalysisFailure failure = AnalysisFailure::none;  // when analyze() returned false
  bool user_listed_model = false;    // --effects was a plain list (not default/all): show before/after
};

// Runs the analysis. Returns false with a one-line message on bad input
// (no full circle, a single run, unknown effect, ...).
bool analyze(const Trajectory& traj, const AnalysisOptions& options, AnalysisResult& out,
             std::string& error);

// The JSON of DESIGN.md.
std::string to_json(const AnalysisResult& r);

// A human-readable report (tables), as `circdiag fit` prints it.
std::string to_text(const AnalysisResult& r);

// The model's value (µm) of the first parameter of `effect`, if fitted.
std::optional<double> fitted_value(const AnalysisResult& r, const std::string& effect);

// The pieces of to_json / to_text that other writers of results use
// (algo/series.cc): a number (null when not finite), a quoted string, an
// effect's parameters in DESIGN.md order, and "8.0 ± 0.1 µm".
std::string json_number(double v);
std::string json_string(const std::string& s);
std::string json_params(const std::string& effect, const std::map<std::string, double>& params);
std::string text_value_with_u(double v, double u, const std::string& unit);

}  // namespace circdiag
