// The joint least-squares fit of a model (a list of effects) to the radial
// deviation of both runs, and the noise floor. Errors are values.
#pragma once
#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "effect.h"

namespace circdiag {

// An effect in a model; `fixed` gives its nonlinear parameter instead of a search.
struct ModelTerm {
  std::string name;
  bool fixed = false;
  double nonlinear = 0;
};

struct FittedEffect {
  std::string name;
  std::map<std::string, double> params;  // in DESIGN.md units
  double contribution_um = 0;            // RMS of this effect's part of the model
  double nonlinear = 0;
  double residual_without_um = -1;       // residual RMS of the model without this effect (-1: not computed)
  double significance = 0;               // RMS explained by it alone given the rest (µm)
  bool nonlinear_searched = false;       // the nonlinear parameter was fitted (not given with --effects)
  // Standard uncertainty of each reported value (same keys and units as
  // params; NaN where it cannot be told): algo/uncertainty.h.
  std::map<std::string, double> params_u;
};

enum class FitStatus { ok, no_samples, unknown_effect, singular };
const char* fit_status_message(FitStatus s);

struct FitResult {
  FitStatus status = FitStatus::no_samples;
  std::vector<FittedEffect> effects;
  Eigen::VectorXd model_um;     // per row of the test
  Eigen::VectorXd residual_um;  // measured - model
  double residual_rms_um = 0;
  double rss_um2 = 0;
  // The least-squares problem behind it, for the significance and the
  // suggestions (so that they need no second pass over the rows): the
  // design (rows x columns, effects in report order), the coefficients and
  // (A^T A)^-1. Empty unless status is ok; analyze() lets go of the design
  // once it is done with it.
  std::shared_ptr<const Eigen::MatrixXd> design;
  Eigen::VectorXd coef;
  Eigen::MatrixXd inverse_normal;
};

// The fitted values by effect name (each effect's params), as a shape
// that reads another effect's (Effect::shape_reads) sees them: FitContext::fitted.
EffectValues fitted_values(const FitResult& fit);
// The values of the named effects in `values` (the ones it has).
EffectValues read_values(const EffectValues& values, const std::vector<std::string>& names);
// Whether values read for a shape moved beyond 0.2 % (and 1e-3 in their unit).
bool values_moved(const EffectValues& before, const EffectValues& now);

// Least squares on a design matrix: the normal equations of the
// column-equilibrated matrix, solved by Eigen's LDLT after a conditioning
// check (cond(A) < 1e6, from the eigenvalues of the p x p matrix). Returns
// false when the columns cannot be told apart. Optionally (A^T A)^-1.
bool solve_least_squares(const Eigen::MatrixXd& design, const Eigen::VectorXd& measured, Eigen::VectorXd& coef,
                         Eigen::MatrixXd* inverse_normal);

// Fits the terms jointly (solve_least_squares on the design matrix).
// Nonlinear parameters: a grid search on the residual of the other terms,
// refined by golden section, then a joint refit; deadband shapes iterate on
// their own size. `center` need not be listed: it is always added.
FitResult fit_model(const FitContext& ctx, const std::vector<ModelTerm>& terms);

// The RMS (µm) each term explains given all the others, from the same
// least-squares problem (partial sums of squares via the inverse normal
// matrix): one decomposition for all terms. Fills FittedEffect::significance
// and residual_without_um.
void add_term_significance(const FitContext& ctx, FitResult& fit);

// Backward elimination with the nonlinear parameters held at the fitted
// values: drops, one at a time, the term that explains least given all the
// others (its partial sum of squares, as add_term_significance) while that is
// below min_explained_um (RMS). One design matrix and one set of normal
// equations serve the whole elimination: each step is a p x p solve.
// Returns the names dropped, weakest first; `center` is never dropped.
std::vector<std::string> eliminate_insignificant(const FitContext& ctx, const FitResult& fit,
                                                 double min_explained_um);

// Tries one more effect on top of a fitted model without refitting it: the
// new columns against the model's residual, orthogonalised to the model's
// columns (Frisch-Waugh-Lovell), so the residual and the new effect's
// coefficients are those of the joint fit with the model's nonlinear
// parameters held. One design matrix for all the effects tried.
//
// On a fast servo (more than one row per millisecond) the search of a
// nonlinear parameter scores its candidates on every s-th row (s up to one
// row per ms, and only as far as the effect's signature for every candidate
// stays resolved: Effect::coarsest_row_spacing_s); the value found is then
// fitted on every row. A 1 kHz capture is searched on every row.
class ModelExtender {
 public:
  ModelExtender(const FitContext& ctx, const FitResult& base);
  ~ModelExtender();
  bool ready() const { return full_.ready; }
  double residual_rms_um() const {
    return std::sqrt(full_.rss / static_cast<double>(std::max<Eigen::Index>(1, full_.residual.size())));
  }
  // The effect as it would be fitted, and the model's residual RMS with it.
  // Safe to call from several threads at once.
  bool try_add(const ModelTerm& term, FittedEffect& effect, double& residual_rms_um) const;
  // The reduction of the model's sum of squares (µm²) if `cols` were added:
  // the inner loop of every search. Allocates nothing.
  double score(const Eigen::MatrixXd& cols) const { return full_.reduction(cols, nullptr); }
  // The row step the search of `effect` over these candidates uses (1: every row).
  int search_stride(const Effect& effect, const std::vector<double>& candidates) const;

  // The model's columns on a set of rows, their inverse normal matrix and
  // the residual orthogonal to them.
  struct Projection {
    std::shared_ptr<const Eigen::MatrixXd> design;
    Eigen::MatrixXd gram_inv;
    Eigen::VectorXd residual;
    double rss = 0;
    bool ready = false;
    double reduction(const Eigen::MatrixXd& cols, Eigen::VectorXd* coef) const;
  };
  // Every stride-th row of the test and of the model. The stride depends
  // on the servo period only, so there is one, built by the first search
  // that uses it.
  struct Decimated;

 private:
  const Decimated* decimated(int stride) const;
  const FitContext& ctx_;
  Projection full_;
  mutable std::mutex decimated_mutex_;
  mutable std::unique_ptr<Decimated> decimated_;
};

// Standard deviation of the sensor noise, estimated from the second
// differences of the radial deviation within each run (median absolute
// deviation, so spikes and steps do not count). µm.
double estimate_noise_floor_um(const CircleTest& test);

// Parses an --effects list: names, `default`, `all`, and `name.param=value`
// to fix a nonlinear parameter. Returns false with a message on an unknown name.
// With `plane` (the test's axes): `default` and `all` are that plane's
// effects, and an effect of another plane (backlash_y in ZX) is refused;
// without it any effect of the library is accepted and `default` / `all`
// stand for XY's (a configuration checked before the test's plane is known).
bool parse_model_terms(const std::string& text, std::vector<ModelTerm>& out, bool& all, std::string& error,
                       const PlaneAxes* plane = nullptr);

// The starting model `default` stands for (in XY).
std::vector<std::string> default_model();

}  // namespace circdiag
