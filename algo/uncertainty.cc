#include "uncertainty.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace circdiag {

namespace {

constexpr double kPi = 3.14159265358979323846;
const double kNaN = std::numeric_limits<double>::quiet_NaN();

// One fitted effect's coordinates in the linearised problem.
struct Coordinates {
  const Effect* effect = nullptr;
  Eigen::Index col0 = 0;  // its linear coefficients in J and in the fit's coefficients
  int ncols = 0;
  Eigen::Index nonlinear = -1;  // the column of its searched nonlinear parameter, -1: none
};

// d/dθ of an effect's part of the model, A(θ) c, by central differences
// (a step small enough that a phase over the whole capture moves by
// about 1e-3 rad).
void nonlinear_column(const FitContext& ctx, const Effect& e, double theta,
                      const Eigen::VectorXd& c, Eigen::Ref<Eigen::VectorXd> out) {
  const Eigen::Index n = out.size();
  const double h = std::max(1e-6 * std::fabs(theta), 1e-9);
  Eigen::MatrixXd plus(n, e.columns()), minus(n, e.columns());
  e.design(ctx, theta + h, plus);
  e.design(ctx, std::max(theta - h, 0.5 * theta), minus);
  out = (plus - minus) * c / (theta + h - std::max(theta - h, 0.5 * theta));
}

// How the model's shapes move with one linear coefficient (coefficient a
// of coords[i]) beyond that coefficient's own column: a deadband's column
// c * shape(|c|) moves with c through the shape too (the take-up after
// each reversal lasts longer), and a shape that reads the effect's value
// (Effect::shape_reads: the deadband behind a spike) moves with it. Central
// differences; zero when nothing reads it.
bool add_shape_slope(const FitContext& ctx, const std::vector<Coordinates>& coords, const FitResult& fit,
                     std::size_t i, int a, Eigen::Ref<Eigen::VectorXd> col) {
  const Effect& e = *coords[i].effect;
  const double c = fit.coef(coords[i].col0 + a);
  const bool self = e.shape_depends_on_size() && a == 0 && std::fabs(c) > 0.02;  // no deadband to speak of: the step alone
  std::vector<std::size_t> readers;
  for (std::size_t j = 0; j < coords.size(); ++j) {
    if (j == i && self) {
      readers.push_back(j);
      continue;
    }
    const std::vector<std::string> reads = coords[j].effect->shape_reads();
    if (std::find(reads.begin(), reads.end(), e.name()) != reads.end()) readers.push_back(j);
  }
  if (readers.empty() || !ctx.fitted) return false;
  const double h = std::max(0.01 * std::fabs(c), 1e-3);
  const Eigen::Index n = col.size();
  for (double sign : {1.0, -1.0}) {
    Eigen::VectorXd moved = fit.coef.segment(coords[i].col0, coords[i].ncols);
    moved(a) += sign * h;
    EffectValues values = *ctx.fitted;
    values[e.name()] = e.report(moved, fit.effects[i].nonlinear);
    const FitContext at{ctx.traj, ctx.test, &values};
    for (std::size_t j : readers) {
      const Effect& r = *coords[j].effect;
      Eigen::MatrixXd cols(n, r.columns());
      const double nonlinear = j == i && self ? std::fabs(moved(0)) : fit.effects[j].nonlinear;
      r.design(at, nonlinear, cols);
      col += (sign / (2 * h)) * (cols * fit.coef.segment(coords[j].col0, coords[j].ncols));
    }
  }
  return true;
}

// The part of d/dθ of the model (θ coords[i]'s searched nonlinear
// parameter) in the shapes of the other effects that read its value.
void add_readers_nonlinear(const FitContext& ctx, const std::vector<Coordinates>& coords, const FitResult& fit,
                           std::size_t i, Eigen::Ref<Eigen::VectorXd> out) {
  const Effect& e = *coords[i].effect;
  if (!ctx.fitted) return;
  const double theta = fit.effects[i].nonlinear, h = std::max(1e-6 * std::fabs(theta), 1e-9);
  const double lo = std::max(theta - h, 0.5 * theta);
  const Eigen::VectorXd c = fit.coef.segment(coords[i].col0, coords[i].ncols);
  for (std::size_t j = 0; j < coords.size(); ++j) {
    const std::vector<std::string> reads = coords[j].effect->shape_reads();
    if (j == i || std::find(reads.begin(), reads.end(), e.name()) == reads.end()) continue;
    const Effect& r = *coords[j].effect;
    const Eigen::Index n = out.size();
    Eigen::MatrixXd plus(n, r.columns()), minus(n, r.columns());
    EffectValues values = *ctx.fitted;
    values[e.name()] = e.report(c, theta + h);
    r.design(FitContext{ctx.traj, ctx.test, &values}, fit.effects[j].nonlinear, plus);
    values[e.name()] = e.report(c, lo);
    r.design(FitContext{ctx.traj, ctx.test, &values}, fit.effects[j].nonlinear, minus);
    out += (plus - minus) * fit.coef.segment(coords[j].col0, coords[j].ncols) / (theta + h - lo);
  }
}

}  // namespace

bool equilibrated_inverse(const Eigen::MatrixXd& gram, Eigen::MatrixXd& out) {
  const Eigen::Index q = gram.rows();
  Eigen::VectorXd scale(q);
  for (Eigen::Index a = 0; a < q; ++a) {
    if (!(gram(a, a) > 0) || !std::isfinite(gram(a, a))) return false;
    scale(a) = 1 / std::sqrt(gram(a, a));
  }
  const Eigen::MatrixXd eq = scale.asDiagonal() * gram * scale.asDiagonal();
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(eq, Eigen::EigenvaluesOnly);
  if (eig.info() != Eigen::Success || eig.eigenvalues()(0) < 1e-12 * eig.eigenvalues()(q - 1))
    return false;
  Eigen::LDLT<Eigen::MatrixXd> ldlt(eq);
  if (ldlt.info() != Eigen::Success) return false;
  out = scale.asDiagonal() * ldlt.solve(Eigen::MatrixXd::Identity(q, q)) * scale.asDiagonal();
  return out.allFinite();
}

namespace {

// The reported values' standard uncertainties of one effect from the
// covariance of its coordinates (reported_uncertainty, below).
std::map<std::string, double> reported_u(const FittedEffect& f, const Coordinates& co,
                                         const Eigen::VectorXd& coef, const FitCovariance& cov) {
  const int k = co.ncols, m = k + (co.nonlinear >= 0 ? 1 : 0);
  std::vector<Eigen::Index> at;
  for (int j = 0; j < k; ++j) at.push_back(co.col0 + j);
  if (co.nonlinear >= 0) at.push_back(co.nonlinear);
  Eigen::VectorXd x(m), step(m);
  x.head(k) = coef.segment(co.col0, k);
  if (co.nonlinear >= 0) x(k) = f.nonlinear;
  Eigen::MatrixXd white(m, m), sandwich(m, m);
  for (int a = 0; a < m; ++a) {
    step(a) = cov.step(at[a]);
    for (int b = 0; b < m; ++b) {
      white(a, b) = cov.white(at[a], at[b]);
      sandwich(a, b) = cov.sandwich(at[a], at[b]);
    }
  }
  std::map<std::string, double> u =
      reported_uncertainty(*co.effect, x, co.nonlinear >= 0, f.nonlinear, white, sandwich, &step);
  // A nonlinear parameter given with --effects is no estimate; one that was
  // searched but could not be resolved has no uncertainty to give.
  if (const std::string nl = co.effect->nonlinear_param(); !nl.empty() && co.nonlinear < 0)
    u[nl] = f.nonlinear_searched ? kNaN : 0.0;
  return u;
}

}  // namespace

std::map<std::string, double> reported_uncertainty(const Effect& effect, const Eigen::VectorXd& x,
                                                   bool with_nonlinear, double nonlinear,
                                                   const Eigen::MatrixXd& white,
                                                   const Eigen::MatrixXd& sandwich,
                                                   const Eigen::VectorXd* step) {
  const int m = static_cast<int>(x.size()), k = m - (with_nonlinear ? 1 : 0);
  auto report = [&](const Eigen::VectorXd& v) {
    return effect.report(v.head(k), with_nonlinear ? v(k) : nonlinear);
  };
  const std::map<std::string, double> base = report(x);
  std::map<std::string, Eigen::VectorXd> grad;
  for (const auto& kv : base) grad[kv.first] = Eigen::VectorXd::Zero(m);
  for (int j = 0; j < m; ++j) {
    const double sd = std::sqrt(std::max(0.0, std::max(white(j, j), sandwich(j, j))));
    double h = 1e-4 * (std::fabs(x(j)) + sd) + 1e-12;
    if (j == k) h = std::min(h, 0.25 * std::fabs(x(j)));  // a nonlinear parameter stays positive
    Eigen::VectorXd up = x, down = x;
    up(j) += h;
    down(j) -= h;
    const auto pu = report(up), pd = report(down);
    for (auto& [name, g] : grad) {
      double d = pu.at(name) - pd.at(name);
      if (name.size() > 4 && name.compare(name.size() - 4, 4, "_rad") == 0)
        d = std::remainder(d, 2 * kPi);
      g(j) = d / (2 * h);
    }
  }
  std::map<std::string, double> u;
  for (const auto& [name, g] : grad) {
    const double shortfall = step ? g.dot(*step) : 0.0;
    const double var = std::max(g.dot(white * g), g.dot(sandwich * g)) + shortfall * shortfall;
    u[name] = std::isfinite(var) && var >= 0 ? std::sqrt(var) : kNaN;
  }
  return u;
}

int sandwich_blocks(Eigen::Index rows, const UncertaintyOptions& options) {
  return static_cast<int>(std::clamp<Eigen::Index>(rows / std::max(1, options.min_rows_per_block), 2,
                                                   std::max(2, options.blocks)));
}

Eigen::MatrixXd block_score_meat(const Eigen::Ref<const Eigen::MatrixXd>& jac,
                                 const Eigen::Ref<const Eigen::VectorXd>& e, int blocks,
                                 double* block_mean_var) {
  const Eigen::Index n = jac.rows(), q = jac.cols();
  Eigen::MatrixXd meat = Eigen::MatrixXd::Zero(q, q);
  double mean_var = 0;
  for (int b = 0; b < blocks; ++b) {
    const Eigen::Index r0 = n * b / blocks, r1 = n * (b + 1) / blocks;
    const Eigen::VectorXd score = jac.middleRows(r0, r1 - r0).transpose() * e.segment(r0, r1 - r0);
    meat.noalias() += score * score.transpose();
    const double sum = e.segment(r0, r1 - r0).sum();
    mean_var += sum * sum / static_cast<double>(std::max<Eigen::Index>(1, r1 - r0));
  }
  if (block_mean_var) *block_mean_var = mean_var / blocks;
  return meat;
}

FitCovariance add_uncertainties(const FitContext& given, FitResult& fit,
                                const UncertaintyOptions& options) {
  FitCovariance cov;
  if (fit.status != FitStatus::ok) return cov;
  // The effects' shapes as the fit made them (a shape may read another's value).
  const EffectValues values = fitted_values(fit);
  const FitContext ctx{given.traj, given.test, &values};
  const Eigen::Index n = static_cast<Eigen::Index>(ctx.test.samples());
  std::vector<Coordinates> coords;
  Eigen::Index p = 0;
  for (const FittedEffect& f : fit.effects) {
    Coordinates c;
    c.effect = find_effect(f.name);
    if (!c.effect) return cov;
    c.col0 = p;
    c.ncols = c.effect->columns();
    p += c.ncols;
    coords.push_back(c);
  }
  if (fit.coef.size() != p || fit.residual_um.size() != n) return cov;
  // The searched nonlinear parameters, weakest effect last (dropped first
  // if the linearised problem cannot be solved with it).
  std::vector<std::size_t> searched;
  for (std::size_t i = 0; i < coords.size(); ++i)
    if (fit.effects[i].nonlinear_searched && !coords[i].effect->nonlinear_param().empty() &&
        fit.effects[i].nonlinear > 0)
      searched.push_back(i);
  std::stable_sort(searched.begin(), searched.end(), [&](std::size_t a, std::size_t b) {
    return fit.effects[a].significance > fit.effects[b].significance;
  });
  // K: the linear columns (the fit's own design, or built again), then
  // the derivatives of the model along each searched nonlinear parameter.
  Eigen::MatrixXd jac(n, p + static_cast<Eigen::Index>(searched.size()));
  if (fit.design && fit.design->rows() == n && fit.design->cols() == p) {
    jac.leftCols(p) = *fit.design;
  } else {
    for (std::size_t i = 0; i < coords.size(); ++i)
      coords[i].effect->design(ctx, fit.effects[i].nonlinear,
                               jac.middleCols(coords[i].col0, coords[i].ncols));
  }
  for (std::size_t s = 0; s < searched.size(); ++s) {
    const std::size_t i = searched[s];
    nonlinear_column(ctx, *coords[i].effect, fit.effects[i].nonlinear,
                     fit.coef.segment(coords[i].col0, coords[i].ncols),
                     jac.col(p + static_cast<Eigen::Index>(s)));
    add_readers_nonlinear(ctx, coords, fit, i, jac.col(p + static_cast<Eigen::Index>(s)));
  }
  // A deadband's size is found as a fixed point (its coefficient with the
  // shape of its own size), not by least squares over the size: the
  // estimating equations are K^T e = 0 with K the columns as the fit uses
  // them, while the model moves with J = K plus the shapes' slope.
  std::vector<std::pair<Eigen::Index, Eigen::VectorXd>> slopes;
  for (std::size_t i = 0; i < coords.size(); ++i)
    for (int a = 0; a < coords[i].ncols; ++a) {
      Eigen::VectorXd slope = Eigen::VectorXd::Zero(n);
      if (add_shape_slope(ctx, coords, fit, i, a, slope)) slopes.push_back({coords[i].col0 + a, std::move(slope)});
    }
  Eigen::MatrixXd inverse, gram;
  std::size_t kept = searched.size();
  for (;; --kept) {
    gram = jac.transpose() * jac;
    if (equilibrated_inverse(gram, inverse)) break;
    if (kept == 0) return cov;
    jac = jac.leftCols(jac.cols() - 1).eval();
  }
  for (std::size_t s = 0; s < searched.size(); ++s) {
    if (s < kept)
      coords[searched[s]].nonlinear = p + static_cast<Eigen::Index>(s);
    else
      cov.nonlinear_dropped.push_back(fit.effects[searched[s]].name);
  }
  const Eigen::Index q = jac.cols();
  cov.rows = n;
  cov.coordinates = q;
  const Eigen::VectorXd& e = fit.residual_um;
  // H = K^T J, the derivative of the estimating equations (jac holds K).
  Eigen::MatrixXd h = gram;
  for (const auto& [col, slope] : slopes) h.col(col) += jac.transpose() * slope;
  Eigen::VectorXd scale = gram.diagonal().cwiseSqrt().cwiseInverse();
  Eigen::FullPivLU<Eigen::MatrixXd> lu(scale.asDiagonal() * h * scale.asDiagonal());
  if (!lu.isInvertible()) return cov;
  const Eigen::MatrixXd h_inv = scale.asDiagonal() * lu.inverse() * scale.asDiagonal();
  const double dof = static_cast<double>(std::max<Eigen::Index>(1, n - q));
  const double s2 = e.squaredNorm() / dof;
  cov.white = s2 * h_inv * gram * h_inv.transpose();
  // Block sandwich: every block's score is one draw of K^T e.
  const int blocks = sandwich_blocks(n, options);
  cov.blocks = blocks;
  double block_mean_var = 0;
  const Eigen::MatrixXd meat = block_score_meat(jac, e, blocks, &block_mean_var);
  const double correction = blocks / (blocks - 1.0) * (static_cast<double>(n) - 1) / dof;
  cov.sandwich = correction * h_inv * meat * h_inv.transpose();
  cov.effective_rows = block_mean_var > 0
                           ? static_cast<double>(n) * std::min(1.0, s2 / block_mean_var)
                           : static_cast<double>(n);
  // The fit stops its searches short of the solution of its estimating
  // equations; one Newton step from the fitted values, H^-1 K^T e, is how
  // far it stopped from it.
  cov.step = h_inv * (jac.transpose() * e);
  cov.ok = true;
  for (std::size_t i = 0; i < coords.size(); ++i)
    fit.effects[i].params_u = reported_u(fit.effects[i], coords[i], fit.coef, cov);
  return cov;
}

}  // namespace circdiag
