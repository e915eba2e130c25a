// The joint least-squares fit of a model (a list of effects) to the radial
// deviation of both runs, and the noise floor. Errors are values.
#pragma once
#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <map>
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
};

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
class ModelExtender {
 public:
  ModelExtender(const FitContext& ctx, const FitResult& base);
  bool ready() const { return ready_; }
  double residual_rms_um() const { return std::sqrt(rss_ / static_cast<double>(std::max<Eigen::Index>(1, design_.rows()))); }
  // The effect as it would be fitted, and the model's residual RMS with it.
  bool try_add(const ModelTerm& term, FittedEffect& effect, double& residual_rms_um) const;
  // The reduction of the model's sum of squares (µm²) if `cols` were added:
  // the inner loop of every search. Allocates nothing.
  double score(const Eigen::MatrixXd& cols) const;

 private:
  double reduction(const Eigen::MatrixXd& cols, Eigen::VectorXd* coef) const;
  const FitContext& ctx_;
  Eigen::MatrixXd design_, gram_inv_;
  Eigen::VectorXd residual_;
  double rss_ = 0;
  bool ready_ = false;
};

// Standard deviation of the sensor noise, estimated from the second
// differences of the radial deviation within each run (median absolute
// deviation, so spikes and steps do not count). µm.
double estimate_noise_floor_um(const CircleTest& test);

// Parses an --effects list: names, `default`, `all`, and `name.param=value`
// to fix a nonlinear parameter. Returns false with a message on an unknown name.
bool parse_model_terms(const std::string& text, std::vector<ModelTerm>& out, bool& all, std::string& error);

// The starting model `default` stands for.
std::vector<std::string> default_model();

}  // namespace circdiag
