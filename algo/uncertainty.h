// The standard uncertainty of every value a fit reports (FittedEffect::
// params_u), from the fit's covariance with the noise estimated from the
// residual itself, so that a residual with structure (a missing effect,
// correlated noise, a model that is only close to the machine) widens it
// instead of hiding behind tens of thousands of samples that are not
// independent. docs/uncertainty.md says how, and shows the calibration.
#pragma once
#include <Eigen/Dense>
#include <map>
#include <string>

#include "fit.h"

namespace circdiag {

struct UncertaintyOptions {
  // Contiguous blocks of rows (in capture order) for the block sandwich:
  // each block's score J_b^T e_b is one independent draw, so the residual
  // may be correlated over anything shorter than a block.
  int blocks = 32;
  // A block holds at least this many rows (fewer blocks on a short capture).
  int min_rows_per_block = 64;
};

// The covariance of all fitted coordinates (every effect's linear
// coefficients, in report order, then the nonlinear parameters that were
// searched), and how it was found. For tests and docs.
struct FitCovariance {
  bool ok = false;
  Eigen::MatrixXd white;  // s^2 (J^T J)^-1, s^2 = RSS / (n - q): independent rows
  Eigen::MatrixXd
      sandwich;  // (J^T J)^-1 (sum_b J_b^T e_b e_b^T J_b) (J^T J)^-1, small-sample corrected
  // One Gauss-Newton step from the fitted values: how far the fit's own
  // searches stopped from the least-squares optimum (added to u).
  Eigen::VectorXd step;
  int blocks = 0;
  Eigen::Index rows = 0, coordinates = 0;
  // Effective number of independent rows the residual is worth, n times
  // s^2 over the variance of its block means scaled to one row (n when
  // the residual is white; much less when it has structure).
  double effective_rows = 0;
  std::vector<std::string> nonlinear_dropped;  // searched, but not resolved: their u is NaN
};

// Linearises the fit at its solution (the nonlinear parameters through
// numerical derivatives of their effect's columns, a deadband's size
// through its own shape), and fills params_u of every effect: for each
// reported value, the larger of its white-noise and its block-sandwich
// variance, through the gradient of the effect's report() (the delta
// method). A nonlinear parameter given with --effects has u 0. Needs the
// fit's design (FitResult::design) or rebuilds it.
FitCovariance add_uncertainties(const FitContext& ctx, FitResult& fit,
                                const UncertaintyOptions& options = {});

// The pieces of add_uncertainties that a joint fit of several tests
// (algo/series.cc) uses on its own stacked problem:
//
// The standard uncertainty of each value `effect.report()` gives, from the
// covariance of its coordinates x (its linear coefficients, then its
// nonlinear parameter when with_nonlinear): the delta method through the
// gradient of report() (central differences, angles wrapped), the larger
// of the white and the sandwich variance, plus the projection of `step`
// (where the fit stopped short) when given.
std::map<std::string, double> reported_uncertainty(const Effect& effect, const Eigen::VectorXd& x,
                                                   bool with_nonlinear, double nonlinear,
                                                   const Eigen::MatrixXd& white,
                                                   const Eigen::MatrixXd& sandwich,
                                                   const Eigen::VectorXd* step = nullptr);
// Inverse of a symmetric positive matrix (a normal matrix J^T J) after
// equilibration, with the conditioning check of solve_least_squares
// (cond(J) < 1e6). False when it cannot be inverted.
bool equilibrated_inverse(const Eigen::MatrixXd& gram, Eigen::MatrixXd& out);
// How many contiguous blocks the sandwich cuts `rows` rows into.
int sandwich_blocks(Eigen::Index rows, const UncertaintyOptions& options);
// The block sandwich's meat: the sum over `blocks` contiguous blocks of rows
// of (K_b^T e_b)(K_b^T e_b)^T (uncorrected), and the mean over blocks of
// (sum e_b)^2 / rows_b when asked.
Eigen::MatrixXd block_score_meat(const Eigen::Ref<const Eigen::MatrixXd>& jac,
                                 const Eigen::Ref<const Eigen::VectorXd>& e, int blocks,
                                 double* block_mean_var = nullptr);

}  // namespace circdiag
