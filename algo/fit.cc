#include "fit.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <sstream>

#include "products.h"

namespace circdiag {

const char* fit_status_message(FitStatus s) {
  switch (s) {
    case FitStatus::ok: return "ok";
    case FitStatus::no_samples: return "no samples to fit";
    case FitStatus::unknown_effect: return "unknown effect in the model (or one of an axis not in the test's plane)";
    case FitStatus::singular: return "the model's effects cannot be told apart on this test";
  }
  return "?";
}

std::vector<std::string> default_model() { return default_model_names(); }

bool parse_model_terms(const std::string& text, std::vector<ModelTerm>& out, bool& all, std::string& error,
                       const PlaneAxes* plane) {
  out.clear();
  const PlaneAxes axes = plane ? *plane : kPlaneXY;
  all = false;
  auto add = [&](const std::string& name) {
    for (const auto& t : out)
      if (t.name == name) return;
    out.push_back({name, false, 0});
  };
  std::stringstream in(text);
  std::string item;
  while (std::getline(in, item, ',')) {
    std::size_t b = item.find_first_not_of(" \t"), e = item.find_last_not_of(" \t");
    if (b == std::string::npos) continue;
    item = item.substr(b, e - b + 1);
    if (item == "default") {
      for (const auto& n : default_model_names(axes)) add(n);
      continue;
    }
    if (item == "all") {
      all = true;
      for (const auto& n : effect_names_in_plane(axes)) add(n);
      continue;
    }
    std::size_t eq = item.find('=');
    std::string name = item.substr(0, item.find('.'));
    const Effect* ef = find_effect(name);
    if (!ef) {
      error = "unknown effect '" + printable_message(name, 60) + "' (known: ";
      for (const auto& n : effect_names()) error += n + (n == effect_names().back() ? ")" : ", ");
      return false;
    }
    if (plane && !effect_in_plane(*ef, *plane)) {
      error = not_in_plane_message(name, *plane);
      return false;
    }
    add(name);
    if (eq != std::string::npos) {
      std::string param = item.substr(name.size() + 1, eq - name.size() - 1);
      if (param != ef->nonlinear_param()) {
        error = "'" + printable_message(item, 60) + "': only the nonlinear parameter '" +
                (ef->nonlinear_param().empty() ? std::string("(none)") : ef->nonlinear_param()) +
                "' of " + name + " can be given";
        return false;
      }
      char* end = nullptr;
      std::string num = item.substr(eq + 1);
      double v = std::strtod(num.c_str(), &end);
      if (num.empty() || end != num.c_str() + num.size() || !std::isfinite(v) || v <= 0) {
        error = "'" + printable_message(item, 60) + "': not a positive number";
        return false;
      }
      for (auto& t : out)
        if (t.name == name) t = {name, true, v};
    }
  }
  if (out.empty()) {
    error = "the model is empty (give --effects)";
    return false;
  }
  return true;
}

double estimate_noise_floor_um(const CircleTest& test) {
  std::vector<double> d2;
  d2.reserve(test.samples());
  for (std::size_t r = 1; r + 1 < test.samples(); ++r) {
    if (test.run_of[r - 1] != test.run_of[r + 1]) continue;
    d2.push_back(test.radial_dev_um[r + 1] - 2 * test.radial_dev_um[r] + test.radial_dev_um[r - 1]);
  }
  if (d2.size() < 10) return 0;
  auto median = [](std::vector<double>& v) {
    std::size_t mid = v.size() / 2;
    std::nth_element(v.begin(), v.begin() + static_cast<long>(mid), v.end());
    return v[mid];
  };
  double m = median(d2);
  for (double& v : d2) v = std::fabs(v - m);
  return 1.4826 * median(d2) / std::sqrt(6.0);
}

namespace {

struct Term {
  const Effect* effect;
  bool searched;    // nonlinear parameter found by search
  double nonlinear;
  Eigen::Index col0;
  int ncols;
};

}  // namespace

bool solve_least_squares(const Eigen::MatrixXd& design, const Eigen::VectorXd& measured, Eigen::VectorXd& coef,
                         Eigen::MatrixXd* inverse_normal) {
  const Eigen::Index p = design.cols();
  // Normal equations of the column-equilibrated design: one pass over the
  // samples (a blocked product), then a p x p problem.
  Eigen::VectorXd norms = design.colwise().norm().transpose();
  if (!(norms.array() > 0).all() || !norms.allFinite()) return false;
  Eigen::VectorXd scale = norms.cwiseInverse();
  Eigen::MatrixXd gram(p, p);
  gram.setZero();
  gram.selfadjointView<Eigen::Lower>().rankUpdate(design.transpose());
  gram = gram.selfadjointView<Eigen::Lower>();
  gram = scale.asDiagonal() * gram * scale.asDiagonal();
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(gram, Eigen::EigenvaluesOnly);
  if (eig.info() != Eigen::Success) return false;
  // cond(A) above 1e6: some combination of effects has no signature of its own.
  if (eig.eigenvalues()(0) < 1e-12 * eig.eigenvalues()(p - 1)) return false;
  Eigen::LDLT<Eigen::MatrixXd> ldlt(gram);
  if (ldlt.info() != Eigen::Success) return false;
  Eigen::VectorXd rhs = scale.asDiagonal() * (design.transpose() * measured);
  coef = scale.asDiagonal() * ldlt.solve(rhs);
  if (inverse_normal)
    *inverse_normal = scale.asDiagonal() * ldlt.solve(Eigen::MatrixXd::Identity(p, p)) * scale.asDiagonal();
  return coef.allFinite();
}

namespace {

// The joint least-squares problem of fit_model: every term's columns in one
// design matrix allocated once, and its normal equations kept up to date
// block by block, so a new nonlinear value for one term costs that term's
// columns and their products, not the whole design again.
class JointProblem {
 public:
  JointProblem(const FitContext& ctx, std::vector<Term>& terms, const Eigen::Map<const Eigen::VectorXd>& measured)
      : ctx_(ctx), terms_(terms), measured_(measured), active_(terms.size(), false) {
    Eigen::Index p = 0;
    for (Term& t : terms_) {
      t.col0 = p;
      p += t.ncols;
    }
    // Not zeroed as a whole (a pass over 8 bytes x rows x columns): every
    // effect's design() fills all its rows; only the columns of terms
    // searched later must read zero until they are set.
    design_.resize(measured.size(), p);
    for (const Term& t : terms_)
      if (t.searched) design_.middleCols(t.col0, t.ncols).setZero();
    gram_.setZero(p, p);
    rhs_.setZero(p);
  }
  bool active(std::size_t i) const { return active_[i]; }
  const Eigen::MatrixXd& design() const { return design_; }
  // |A_t c|^2 of term t's columns times c, from the normal matrix (no pass over the rows).
  double block_norm2(const Term& t, const Eigen::VectorXd& c) const {
    return c.dot(gram_.block(t.col0, t.col0, t.ncols, t.ncols) * c);
  }
  // Hands the design over (the problem is done with it).
  std::shared_ptr<const Eigen::MatrixXd> take_design() {
    return std::make_shared<const Eigen::MatrixXd>(std::move(design_));
  }
  // (A^T A)^-1 over all columns, from the kept normal matrix (equilibrated
  // as in solve_least_squares). False when it cannot be inverted.
  bool inverse_normal(Eigen::MatrixXd& out) const {
    const Eigen::Index p = gram_.cols();
    Eigen::VectorXd scale(p);
    for (Eigen::Index a = 0; a < p; ++a) {
      if (!(gram_(a, a) > 0) || !std::isfinite(gram_(a, a))) return false;
      scale(a) = 1 / std::sqrt(gram_(a, a));
    }
    Eigen::LDLT<Eigen::MatrixXd> ldlt(scale.asDiagonal() * gram_ * scale.asDiagonal());
    if (ldlt.info() != Eigen::Success) return false;
    out = scale.asDiagonal() * ldlt.solve(Eigen::MatrixXd::Identity(p, p)) * scale.asDiagonal();
    return out.allFinite();
  }

  // Term i with this nonlinear value, in the model from now on.
  void set(std::size_t i, double nonlinear) { set_many({{i, nonlinear}}); }

  // Several terms at once: their columns are designed first, then their
  // products with the design are made in one pass over it (at a million
  // rows the design is 64 MB: each pass is a trip to memory).
  void set_many(const std::vector<std::pair<std::size_t, double>>& changes) {
    if (changes.empty()) return;
    Eigen::Index first_col = design_.cols(), end_col = 0;
    for (const auto& [i, nonlinear] : changes) {
      Term& t = terms_[i];
      t.nonlinear = nonlinear;
      t.effect->design(ctx_, nonlinear, design_.middleCols(t.col0, t.ncols));
      first_col = std::min(first_col, t.col0);
      end_col = std::max(end_col, t.col0 + t.ncols);
      active_[i] = true;
    }
    // The columns between the changed terms' are recomputed too (the same
    // values): one contiguous block keeps it one pass.
    auto block = design_.middleCols(first_col, end_col - first_col);
    tall_transpose_product(design_, block, gram_.middleCols(first_col, end_col - first_col));
    tall_transpose_product(block, measured_, rhs_.segment(first_col, end_col - first_col));
    gram_.middleRows(first_col, end_col - first_col) = gram_.middleCols(first_col, end_col - first_col).transpose();
  }

  // Active terms whose new columns differ from the present ones on a few
  // rows only (a deadband's new size moves only its take-up after each
  // reversal). The new columns are designed into a scratch block and
  // compared with the design 512 rows at a time; the normal equations are
  // corrected by the blocks that differ (the old design times the change,
  // and the change's own products). A pass over the changed columns, not
  // over the whole design.
  void set_sparse(const std::vector<std::pair<std::size_t, double>>& changes) {
    for (const auto& change : changes)
      if (!active_[change.first]) return set_many(changes);  // nothing to correct yet
    std::vector<Eigen::Index> cols;  // design column of each scratch column
    for (const auto& [i, nonlinear] : changes)
      for (Eigen::Index c = 0; c < terms_[i].ncols; ++c) cols.push_back(terms_[i].col0 + c);
    const Eigen::Index k = static_cast<Eigen::Index>(cols.size()), n = design_.rows(), p = design_.cols();
    if (k == 0) return;
    scratch_.resize(n, k);
    Eigen::Index offset = 0;
    for (const auto& [i, nonlinear] : changes) {
      Term& t = terms_[i];
      t.nonlinear = nonlinear;
      t.effect->design(ctx_, nonlinear, scratch_.middleCols(offset, t.ncols));
      offset += t.ncols;
    }
    constexpr Eigen::Index kBlock = 512;
    Eigen::MatrixXd cross = Eigen::MatrixXd::Zero(p, k);  // old design^T change
    Eigen::MatrixXd change_gram = Eigen::MatrixXd::Zero(k, k);
    Eigen::VectorXd change_rhs = Eigen::VectorXd::Zero(k);
    Eigen::MatrixXd change(kBlock, k);
    for (Eigen::Index r0 = 0; r0 < n; r0 += kBlock) {
      const Eigen::Index len = std::min(kBlock, n - r0);
      bool differs = false;
      for (Eigen::Index a = 0; a < k && !differs; ++a) {
        const double* now = design_.col(cols[a]).data() + r0;
        differs = !std::equal(now, now + len, scratch_.col(a).data() + r0);
      }
      if (!differs) continue;
      auto block_change = change.topRows(len);
      for (Eigen::Index a = 0; a < k; ++a)
        block_change.col(a) = scratch_.col(a).segment(r0, len) - design_.col(cols[a]).segment(r0, len);
      cross.noalias() += design_.middleRows(r0, len).transpose() * block_change;
      change_gram.noalias() += block_change.transpose() * block_change;
      change_rhs.noalias() += block_change.transpose() * measured_.segment(r0, len);
      for (Eigen::Index a = 0; a < k; ++a) design_.col(cols[a]).segment(r0, len) = scratch_.col(a).segment(r0, len);
    }
    // (A + D)^T (b + d) = A^T b + A^T d + D^T b + D^T d, with D, d zero
    // outside the changed columns.
    for (Eigen::Index a = 0; a < k; ++a) gram_.col(cols[a]) += cross.col(a);
    for (Eigen::Index a = 0; a < k; ++a)
      for (Eigen::Index b = 0; b < k; ++b) gram_(cols[a], cols[b]) += cross(cols[b], a) + change_gram(a, b);
    for (Eigen::Index a = 0; a < k; ++a) {
      gram_.row(cols[a]) = gram_.col(cols[a]).transpose();
      rhs_(cols[a]) += change_rhs(a);
    }
  }

  // Least squares over the active terms (see solve_least_squares: the same
  // equilibration and conditioning check); coef has zeros for the others.
  bool solve(Eigen::VectorXd& coef, Eigen::VectorXd& residual) const {
    if (!solve(coef)) return false;
    residual = measured_;
    residual.noalias() -= design_ * coef;
    return true;
  }
  // |measured - design coef|² from the normal equations (no pass over the rows).
  double rss(const Eigen::VectorXd& coef) const {
    return measured_.squaredNorm() - 2 * coef.dot(rhs_) + coef.dot(gram_ * coef);
  }
  // The coefficients alone (no pass over the rows).
  bool solve(Eigen::VectorXd& coef) const {
    std::vector<Eigen::Index> cols;
    for (std::size_t i = 0; i < terms_.size(); ++i)
      if (active_[i])
        for (Eigen::Index c = 0; c < terms_[i].ncols; ++c) cols.push_back(terms_[i].col0 + c);
    const Eigen::Index q = static_cast<Eigen::Index>(cols.size());
    Eigen::MatrixXd sub(q, q);
    Eigen::VectorXd sub_rhs(q), scale(q);
    for (Eigen::Index a = 0; a < q; ++a) {
      const double norm2 = gram_(cols[a], cols[a]);
      if (!(norm2 > 0) || !std::isfinite(norm2)) return false;
      scale(a) = 1 / std::sqrt(norm2);
    }
    for (Eigen::Index a = 0; a < q; ++a) {
      sub_rhs(a) = rhs_(cols[a]) * scale(a);
      for (Eigen::Index b = 0; b < q; ++b) sub(a, b) = gram_(cols[a], cols[b]) * scale(a) * scale(b);
    }
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(sub, Eigen::EigenvaluesOnly);
    if (eig.info() != Eigen::Success) return false;
    // cond(A) above 1e6: some combination of effects has no signature of its own.
    if (eig.eigenvalues()(0) < 1e-12 * eig.eigenvalues()(q - 1)) return false;
    Eigen::LDLT<Eigen::MatrixXd> ldlt(sub);
    if (ldlt.info() != Eigen::Success) return false;
    const Eigen::VectorXd solved = scale.asDiagonal() * ldlt.solve(sub_rhs);
    coef.setZero(design_.cols());
    for (Eigen::Index a = 0; a < q; ++a) coef(cols[a]) = solved(a);
    return coef.allFinite();
  }

 private:
  const FitContext& ctx_;
  std::vector<Term>& terms_;
  const Eigen::Map<const Eigen::VectorXd>& measured_;  // the test's radial deviation, not copied
  std::vector<bool> active_;
  Eigen::MatrixXd design_, gram_;  // gram_ = design_^T design_, column blocks of the active terms
  Eigen::MatrixXd scratch_;        // new columns of set_sparse
  Eigen::VectorXd rhs_;            // design_^T measured
};

// Reduction of the residual's sum of squares when it is regressed on cols.
// Small matrices of the search live on the stack: an effect has at most
// kMaxEffectColumns columns, a model at most kMaxModelColumns.
constexpr int kMaxEffectColumns = 8, kMaxModelColumns = 64;
using SmallMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxEffectColumns, kMaxEffectColumns>;
using SmallVector = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kMaxEffectColumns, 1>;
using CrossMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxModelColumns, kMaxEffectColumns>;

// Reduction of the residual's sum of squares when it is regressed on cols.
// Hot path of the search: allocates nothing.
// The products of a few long columns, as column dot products: Eigen's
// general matrix product would pack the whole n x p operand on every call
// (ten times slower at k = 2 on 38 000 rows). Allocates nothing.
void small_gram(const Eigen::MatrixXd& cols, SmallMatrix& gram) {
  gram.resize(cols.cols(), cols.cols());
  tall_transpose_product(cols, cols, gram);
}

double reduction(const Eigen::MatrixXd& cols, const Eigen::VectorXd& residual) {
  SmallMatrix gram;
  small_gram(cols, gram);
  SmallVector rhs(cols.cols());
  tall_transpose_product(cols, residual, rhs);
  Eigen::LDLT<SmallMatrix> ldlt(gram);
  if (ldlt.info() != Eigen::Success) return 0;
  SmallVector beta = ldlt.solve(rhs);
  double r = rhs.dot(beta);
  return std::isfinite(r) ? r : 0;
}

// Searches the nonlinear parameter of one term against a residual; `scorer`
// gives the reduction of the sum of squares for the term's columns (by
// default: the residual regressed on them alone).
using Scorer = std::function<double(const Eigen::MatrixXd& cols)>;

// The term's candidates for the residual: sorted, distinct, positive.
std::vector<double> search_candidates(const FitContext& ctx, const Term& term, const Eigen::VectorXd& residual) {
  std::vector<double> cands = term.effect->candidates(ctx, residual);
  std::sort(cands.begin(), cands.end());
  cands.erase(std::unique(cands.begin(), cands.end()), cands.end());
  cands.erase(std::remove_if(cands.begin(), cands.end(), [](double v) { return !(v > 0); }), cands.end());
  return cands;
}

// The search over given candidates, the columns designed on ctx's rows.
double search_over(const FitContext& ctx, const Term& term, const std::vector<double>& cands, const Scorer& scorer);

double search_nonlinear(const FitContext& ctx, const Term& term, const Eigen::VectorXd& residual,
                        const Scorer& scorer = nullptr) {
  std::vector<double> cands = search_candidates(ctx, term, residual);
  if (cands.empty()) return term.nonlinear;
  Scorer by_residual = [&](const Eigen::MatrixXd& cols) { return reduction(cols, residual); };
  return search_over(ctx, term, cands, scorer ? scorer : by_residual);
}

double search_over(const FitContext& ctx, const Term& term, const std::vector<double>& cands, const Scorer& scorer) {
  if (cands.empty()) return term.nonlinear;
  Eigen::MatrixXd cols(static_cast<Eigen::Index>(ctx.test.samples()), term.ncols);
  auto score = [&](double v) {
    term.effect->design(ctx, v, cols);
    return scorer(cols);
  };
  // Coarse pass over every other candidate (the grids and the spectral
  // neighbourhoods are fine enough that the score varies smoothly between
  // neighbours), then the skipped neighbours of the best one.
  std::vector<double> scored(cands.size(), -1);
  auto score_at = [&](std::size_t i) {
    if (scored[i] < 0) scored[i] = std::max(0.0, score(cands[i]));
    return scored[i];
  };
  std::size_t best = 0;
  double best_score = -1;
  auto consider = [&](std::size_t i) {
    double s = score_at(i);
    if (s > best_score) {
      best_score = s;
      best = i;
    }
  };
  for (std::size_t i = 0; i < cands.size(); i += 2) consider(i);
  if (cands.size() % 2 == 0) consider(cands.size() - 1);
  const std::size_t coarse_best = best;
  if (coarse_best > 0) consider(coarse_best - 1);
  if (coarse_best + 1 < cands.size()) consider(coarse_best + 1);
  // Refinement between the neighbours of the best candidate: successive
  // parabolic steps through the three best points (a few evaluations).
  if (best == 0 || best + 1 >= cands.size()) return cands[best];
  double x0 = cands[best - 1], x1 = cands[best], x2 = cands[best + 1];
  double f0 = score_at(best - 1), f1 = best_score, f2 = score_at(best + 1);
  for (int it = 0; it < 4; ++it) {
    double d = (x1 - x0) * (f1 - f2) - (x1 - x2) * (f1 - f0);
    if (std::fabs(d) < 1e-300) break;
    double x = x1 - 0.5 * ((x1 - x0) * (x1 - x0) * (f1 - f2) - (x1 - x2) * (x1 - x2) * (f1 - f0)) / d;
    if (!(x > x0 && x < x2) || std::fabs(x - x1) < 1e-6 * std::fabs(x1)) break;
    double fx = score(x);
    if (fx <= f1) {  // keep the best in the middle
      if (x < x1) { x0 = x; f0 = fx; } else { x2 = x; f2 = fx; }
      break;
    }
    if (x < x1) { x2 = x1; f2 = f1; } else { x0 = x1; f0 = f1; }
    x1 = x;
    f1 = fx;
  }
  return x1;
}


}  // namespace

// The values of the named effects in `values` (the ones it has).
EffectValues read_values(const EffectValues& values, const std::vector<std::string>& names) {
  EffectValues out;
  for (const std::string& name : names) {
    const auto it = values.find(name);
    if (it != values.end()) out.insert(*it);
  }
  return out;
}

// Whether values read for a shape moved beyond 0.2 % (and 1e-3 in their unit).
bool values_moved(const EffectValues& before, const EffectValues& now) {
  auto differ = [](const EffectValues& a, const EffectValues& b) {
    for (const auto& [name, params] : a) {
      const auto other = b.find(name);
      for (const auto& [param, value] : params) {
        const double then = other == b.end() || !other->second.count(param) ? 0.0 : other->second.at(param);
        if (std::fabs(value - then) > 0.002 * std::fabs(value) + 1e-3) return true;
      }
    }
    return false;
  };
  return differ(before, now) || differ(now, before);
}

EffectValues fitted_values(const FitResult& fit) {
  EffectValues out;
  for (const FittedEffect& f : fit.effects) out[f.name] = f.params;
  return out;
}

FitResult fit_model(const FitContext& given, const std::vector<ModelTerm>& requested) {
  FitResult result;
  const Eigen::Index n = static_cast<Eigen::Index>(given.test.samples());
  if (n < 10) return result;
  // The model's values so far, for the shapes that read another effect's (shape_reads).
  EffectValues current;
  const FitContext ctx{given.traj, given.test, &current};
  // The catalogue's always_in_model() terms first (the set-up), unless requested.
  std::vector<ModelTerm> wanted;
  for (const auto& e : effect_library())
    if (e->always_in_model() && effect_in_plane(*e, {{ctx.test.axes[0], ctx.test.axes[1]}}) &&
        std::none_of(requested.begin(), requested.end(), [&](const ModelTerm& t) { return t.name == e->name(); }))
      wanted.push_back({e->name(), false, 0});
  wanted.insert(wanted.end(), requested.begin(), requested.end());
  std::vector<Term> all;
  for (const ModelTerm& m : wanted) {
    const Effect* e = find_effect(m.name);
    if (!e || !effect_in_plane(*e, {{ctx.test.axes[0], ctx.test.axes[1]}})) {  // no column of another plane's axis
      result.status = FitStatus::unknown_effect;
      return result;
    }
    bool searched = !m.fixed && !e->nonlinear_param().empty();
    double start = m.fixed ? m.nonlinear : 0.0;
    if (!m.fixed && !e->nonlinear_param().empty())
      for (const auto& p : e->params())
        if (p.name == e->nonlinear_param()) start = p.default_value;
    all.push_back({e, searched, start, 0, e->columns()});
  }
  const Eigen::Map<const Eigen::VectorXd> measured(ctx.test.radial_dev_um.data(), n);
  JointProblem problem(ctx, all, measured);
  Eigen::VectorXd coef, residual;
  // What each term's shape read of `current` when it was last designed.
  std::vector<EffectValues> read_at(all.size());
  auto update_current = [&]() {
    for (std::size_t i = 0; i < all.size(); ++i)
      if (problem.active(i))
        current[all[i].effect->name()] = all[i].effect->report(coef.segment(all[i].col0, all[i].ncols), all[i].nonlinear);
  };
  auto designed = [&](const std::vector<std::pair<std::size_t, double>>& changes) {
    for (const auto& change : changes) read_at[change.first] = read_values(current, all[change.first].effect->shape_reads());
  };

  // Phase 1: the terms without a search.
  std::vector<std::pair<std::size_t, double>> unsearched;
  for (std::size_t i = 0; i < all.size(); ++i)
    if (!all[i].searched) unsearched.push_back({i, all[i].nonlinear});
  problem.set_many(unsearched);
  designed(unsearched);
  // The residual is needed here only by the searches of phase 2.
  const bool any_searched = std::any_of(all.begin(), all.end(), [](const Term& t) { return t.searched; });
  if (!(any_searched ? problem.solve(coef, residual) : problem.solve(coef))) {
    result.status = FitStatus::singular;
    return result;
  }
  // Deadband shapes depend on their own size, and shapes that read other
  // effects' values on those: iterate (the coefficients only; the residual
  // once at the end).
  auto iterate_shapes = [&]() {
    for (int it = 0; it < 8; ++it) {
      update_current();
      std::vector<std::pair<std::size_t, double>> changed;
      for (std::size_t i = 0; i < all.size(); ++i) {
        const Term& t = all[i];
        double value = t.nonlinear;
        if (t.effect->shape_depends_on_size()) {
          const double size = std::fabs(coef(t.col0));
          if (std::fabs(size - t.nonlinear) > 0.002 * size + 1e-3) value = size;
        }
        if (value != t.nonlinear || values_moved(read_at[i], read_values(current, t.effect->shape_reads())))
          changed.push_back({i, value});
      }
      if (changed.empty()) return true;
      problem.set_sparse(changed);
      designed(changed);
      if (!problem.solve(coef)) return false;
    }
    return true;
  };
  // Whether another term's shape reads term i's values (a deadband behind a spike).
  auto read_by_others = [&](std::size_t i) {
    for (std::size_t j = 0; j < all.size(); ++j) {
      const std::vector<std::string> reads = all[j].effect->shape_reads();
      if (j != i && problem.active(j) && std::find(reads.begin(), reads.end(), all[i].effect->name()) != reads.end())
        return true;
    }
    return false;
  };
  // Term i's nonlinear parameter searched with the whole model refitted at
  // each candidate (the shapes that read it designed again): for a value
  // that moves other terms' shapes too, the residual of the rest alone
  // would score it against shapes made for another value. The candidates'
  // grid, then parabolic steps (in the log of the value) through the best three.
  auto joint_search = [&](std::size_t i) {
    std::vector<double> cands = search_candidates(ctx, all[i], residual);
    if (cands.empty()) return true;
    auto rss_at = [&](double v) {
      problem.set(i, v);
      designed({{i, v}});
      if (!iterate_shapes() || !problem.solve(coef)) return std::numeric_limits<double>::infinity();
      return problem.rss(coef);
    };
    // Every other candidate, then the skipped neighbours of the best (as search_over).
    std::vector<double> score(cands.size(), std::numeric_limits<double>::quiet_NaN());
    std::size_t best = 0;
    auto consider = [&](std::size_t c) {
      if (std::isnan(score[c])) score[c] = rss_at(cands[c]);
      if (!(score[best] <= score[c])) best = c;
    };
    for (std::size_t c = 0; c < cands.size(); c += 2) consider(c);
    if (cands.size() % 2 == 0) consider(cands.size() - 1);
    const std::size_t coarse_best = best;
    if (coarse_best > 0) consider(coarse_best - 1);
    if (coarse_best + 1 < cands.size()) consider(coarse_best + 1);
    double value = cands[best], best_rss = score[best];
    if (best > 0 && best + 1 < cands.size()) {
      double x0 = std::log(cands[best - 1]), x1 = std::log(cands[best]), x2 = std::log(cands[best + 1]);
      double f0 = score[best - 1], f1 = score[best], f2 = score[best + 1];
      for (int it = 0; it < 4; ++it) {
        const double d = (x1 - x0) * (f1 - f2) - (x1 - x2) * (f1 - f0);
        if (!(std::fabs(d) > 1e-300)) break;
        const double x = x1 - 0.5 * ((x1 - x0) * (x1 - x0) * (f1 - f2) - (x1 - x2) * (x1 - x2) * (f1 - f0)) / d;
        if (!(x > x0 && x < x2) || std::fabs(x - x1) < 1e-4) break;
        const double fx = rss_at(std::exp(x));
        if (fx >= f1) {
          if (x < x1) { x0 = x; f0 = fx; } else { x2 = x; f2 = fx; }
          continue;
        }
        if (x < x1) { x2 = x1; f2 = f1; } else { x0 = x1; f0 = f1; }
        x1 = x;
        f1 = fx;
      }
      if (f1 < best_rss) {
        value = std::exp(x1);
        best_rss = f1;
      }
    }
    return std::isfinite(rss_at(value)) && problem.solve(coef, residual);
  };
  // Search term i's nonlinear parameter again against the rest.
  auto search = [&](std::size_t i) {
    const Term& t = all[i];
    if (problem.active(i) && read_by_others(i)) return joint_search(i);
    update_current();
    Eigen::VectorXd others = residual;
    if (problem.active(i)) others += problem.design().middleCols(t.col0, t.ncols) * coef.segment(t.col0, t.ncols);
    const double value = search_nonlinear(ctx, t, others);
    problem.set(i, value);
    designed({{i, value}});
    return problem.solve(coef, residual);
  };
  // Phase 2 and 3: add each searched term, then search each again against the rest.
  const int searched_terms = static_cast<int>(std::count_if(all.begin(), all.end(), [](const Term& t) { return t.searched; }));
  for (int pass = 0; pass < (searched_terms > 1 ? 2 : 1); ++pass) {
    for (std::size_t i = 0; i < all.size(); ++i) {
      if (!all[i].searched) continue;
      if (!search(i)) {
        result.status = FitStatus::singular;
        return result;
      }
    }
  }
  if (!iterate_shapes()) {
    result.status = FitStatus::singular;
    return result;
  }
  // A searched term whose shape reads others was searched with their first
  // values: once more with the settled ones.
  bool again = false;
  for (std::size_t i = 0; i < all.size(); ++i) {
    if (!all[i].searched || all[i].effect->shape_reads().empty()) continue;
    if (!problem.solve(coef, residual) || !search(i)) {
      result.status = FitStatus::singular;
      return result;
    }
    again = true;
  }
  if (again && !iterate_shapes()) {
    result.status = FitStatus::singular;
    return result;
  }
  if (!problem.solve(coef, residual)) {
    result.status = FitStatus::singular;
    return result;
  }
  // Report in the order of the request (`all` is in that order).
  for (const Term& t : all) {
    FittedEffect f;
    f.name = t.effect->name();
    f.nonlinear = t.nonlinear;
    f.nonlinear_searched = t.searched;
    Eigen::VectorXd c = coef.segment(t.col0, t.ncols);
    f.params = t.effect->report(c, t.nonlinear);
    t.effect->about_commanded_centre(ctx.test, f.params);  // the deviation is taken about the measured centre
    f.contribution_um = std::sqrt(std::max(0.0, problem.block_norm2(t, c)) / static_cast<double>(n));
    result.effects.push_back(f);
  }
  result.model_um = measured - residual;
  result.rss_um2 = residual.squaredNorm();
  result.residual_um = std::move(residual);
  result.residual_rms_um = std::sqrt(result.rss_um2 / static_cast<double>(n));
  if (problem.inverse_normal(result.inverse_normal)) {
    result.coef = coef;
    result.design = problem.take_design();
  }
  result.status = FitStatus::ok;
  return result;
}

}  // namespace circdiag

namespace circdiag {

void add_term_significance(const FitContext& ctx, FitResult& fit) {
  if (fit.status != FitStatus::ok) return;
  const Eigen::Index n = static_cast<Eigen::Index>(ctx.test.samples());
  Eigen::Index p = 0;
  std::vector<Eigen::Index> col0;
  std::vector<const Effect*> effects;
  for (const FittedEffect& f : fit.effects) {
    const Effect* e = find_effect(f.name);
    col0.push_back(p);
    effects.push_back(e);
    p += e->columns();
  }
  Eigen::VectorXd coef;
  Eigen::MatrixXd cov;  // (A^T A)^-1
  if (fit.coef.size() == p && fit.inverse_normal.rows() == p) {
    coef = fit.coef;  // the fit's own problem: no pass over the rows
    cov = fit.inverse_normal;
  } else {
    Eigen::MatrixXd design(n, p);
    for (std::size_t i = 0; i < effects.size(); ++i)
      effects[i]->design(ctx, fit.effects[i].nonlinear, design.middleCols(col0[i], effects[i]->columns()));
    Eigen::VectorXd measured = fit.model_um + fit.residual_um;
    if (!solve_least_squares(design, measured, coef, &cov)) return;
  }
  for (std::size_t i = 0; i < effects.size(); ++i) {
    int k = effects[i]->columns();
    Eigen::VectorXd b = coef.segment(col0[i], k);
    Eigen::MatrixXd block = cov.block(col0[i], col0[i], k, k);
    double delta_rss = b.dot(block.ldlt().solve(b));
    if (!std::isfinite(delta_rss) || delta_rss < 0) delta_rss = 0;
    fit.effects[i].significance = std::sqrt(delta_rss / static_cast<double>(n));
    fit.effects[i].residual_without_um = std::sqrt((fit.rss_um2 + delta_rss) / static_cast<double>(n));
  }
}

}  // namespace circdiag

namespace circdiag {

std::vector<std::string> eliminate_insignificant(const FitContext& ctx, const FitResult& fit,
                                                 double min_explained_um) {
  std::vector<std::string> dropped;
  if (fit.status != FitStatus::ok) return dropped;
  const Eigen::Index n = static_cast<Eigen::Index>(ctx.test.samples());
  std::vector<Eigen::Index> col0, ncols;
  Eigen::Index p = 0;
  for (const FittedEffect& f : fit.effects) {
    col0.push_back(p);
    ncols.push_back(find_effect(f.name)->columns());
    p += ncols.back();
  }
  Eigen::MatrixXd design(n, p);
  for (std::size_t i = 0; i < fit.effects.size(); ++i)
    find_effect(fit.effects[i].name)->design(ctx, fit.effects[i].nonlinear, design.middleCols(col0[i], ncols[i]));
  const Eigen::VectorXd measured = fit.model_um + fit.residual_um;
  // Normal equations of the column-equilibrated design, once.
  Eigen::VectorXd scale = design.colwise().norm().transpose();
  if (!(scale.array() > 0).all() || !scale.allFinite()) return dropped;
  scale = scale.cwiseInverse();
  Eigen::MatrixXd gram(p, p);
  gram.setZero();
  gram.selfadjointView<Eigen::Lower>().rankUpdate(design.transpose());
  gram = scale.asDiagonal() * Eigen::MatrixXd(gram.selfadjointView<Eigen::Lower>()) * scale.asDiagonal();
  const Eigen::VectorXd rhs = scale.asDiagonal() * (design.transpose() * measured);
  design.resize(0, 0);

  std::vector<bool> active(fit.effects.size(), true);
  for (;;) {
    std::vector<Eigen::Index> cols;  // the active columns, term by term
    for (std::size_t i = 0; i < active.size(); ++i)
      if (active[i])
        for (Eigen::Index c = 0; c < ncols[i]; ++c) cols.push_back(col0[i] + c);
    const Eigen::Index q = static_cast<Eigen::Index>(cols.size());
    Eigen::MatrixXd sub(q, q);
    Eigen::VectorXd sub_rhs(q);
    for (Eigen::Index a = 0; a < q; ++a) {
      sub_rhs(a) = rhs(cols[a]);
      for (Eigen::Index b = 0; b < q; ++b) sub(a, b) = gram(cols[a], cols[b]);
    }
    Eigen::LDLT<Eigen::MatrixXd> ldlt(sub);
    if (ldlt.info() != Eigen::Success) break;
    const Eigen::MatrixXd inverse = ldlt.solve(Eigen::MatrixXd::Identity(q, q));
    const Eigen::VectorXd coef = inverse * sub_rhs;
    int weakest = -1;
    double weakest_rms = 1e300;
    Eigen::Index at = 0;
    for (std::size_t i = 0; i < active.size(); ++i) {
      if (!active[i]) continue;
      const Eigen::Index k = ncols[i];
      if (!find_effect(fit.effects[i].name)->always_in_model()) {
        const Eigen::VectorXd b = coef.segment(at, k);
        double delta_rss = b.dot(inverse.block(at, at, k, k).ldlt().solve(b));
        if (!std::isfinite(delta_rss) || delta_rss < 0) delta_rss = 0;
        const double explained_rms = std::sqrt(delta_rss / static_cast<double>(n));
        if (explained_rms < weakest_rms) {
          weakest_rms = explained_rms;
          weakest = static_cast<int>(i);
        }
      }
      at += k;
    }
    if (weakest < 0 || weakest_rms >= min_explained_um) break;
    active[static_cast<std::size_t>(weakest)] = false;
    dropped.push_back(fit.effects[static_cast<std::size_t>(weakest)].name);
  }
  return dropped;
}

struct ModelExtender::Decimated {
  int stride = 1;
  CircleTest test;
  std::unique_ptr<FitContext> ctx;
  Projection projection;
};

namespace {

// Every stride-th row of a circle test; the per-trajectory arrays whole
// (the effects read the motor's path at every servo sample). Built field by
// field so that the full per-row arrays are never copied.
CircleTest every_nth_row(const CircleTest& full, int stride) {
  CircleTest t;
  t.problem = full.problem;
  t.center_x_mm = full.center_x_mm;
  t.center_y_mm = full.center_y_mm;
  t.radius_mm = full.radius_mm;
  t.feed_mm_min = full.feed_mm_min;
  t.servo_period_s = full.servo_period_s;
  t.lag_s = full.lag_s;
  t.lag_x_s = full.lag_x_s;
  t.lag_y_s = full.lag_y_s;
  t.measured_center_offset_x_um = full.measured_center_offset_x_um;
  t.measured_center_offset_y_um = full.measured_center_offset_y_um;
  t.runs = full.runs;
  t.vx_cmd_mm_s = full.vx_cmd_mm_s;
  t.vy_cmd_mm_s = full.vy_cmd_mm_s;
  t.x_motor_mm = full.x_motor_mm;
  t.y_motor_mm = full.y_motor_mm;
  t.vx_motor_mm_s = full.vx_motor_mm_s;
  t.vy_motor_mm_s = full.vy_motor_mm_s;
  auto thin = [stride](const auto& from, auto& to) {
    to.reserve(from.size() / static_cast<std::size_t>(stride) + 1);
    for (std::size_t i = 0; i < from.size(); i += static_cast<std::size_t>(stride)) to.push_back(from[i]);
  };
  thin(full.index, t.index);
  thin(full.run_of, t.run_of);
  thin(full.dir, t.dir);
  thin(full.theta_rad, t.theta_rad);
  thin(full.radial_dev_um, t.radial_dev_um);
  thin(full.cos_theta, t.cos_theta);
  thin(full.sin_theta, t.sin_theta);
  thin(full.cos_theta_fb, t.cos_theta_fb);
  thin(full.sin_theta_fb, t.sin_theta_fb);
  return t;
}

// The residual orthogonal to the design's columns, their inverse normal matrix.
bool project(ModelExtender::Projection& p, const Eigen::VectorXd& measured) {
  Eigen::VectorXd coef;
  if (!solve_least_squares(*p.design, measured, coef, &p.gram_inv)) return false;
  p.residual = measured - *p.design * coef;
  p.rss = p.residual.squaredNorm();
  p.ready = true;
  return true;
}

}  // namespace

ModelExtender::ModelExtender(const FitContext& ctx, const FitResult& base) : ctx_(ctx) {
  if (base.status != FitStatus::ok) return;
  const Eigen::Index n = static_cast<Eigen::Index>(ctx.test.samples());
  Eigen::Index p = 0;
  for (const FittedEffect& f : base.effects) p += find_effect(f.name)->columns();
  if (base.design && base.design->rows() == n && base.design->cols() == p && base.inverse_normal.rows() == p) {
    // The fit's own problem: its design, inverse normal matrix and residual.
    full_.design = base.design;
    full_.gram_inv = base.inverse_normal;
    full_.residual = base.residual_um;
    full_.rss = base.rss_um2;
    full_.ready = true;
    return;
  }
  auto design = std::make_shared<Eigen::MatrixXd>(n, p);
  Eigen::Index c = 0;
  for (const FittedEffect& f : base.effects) {
    const Effect* e = find_effect(f.name);
    e->design(ctx, f.nonlinear, design->middleCols(c, e->columns()));
    c += e->columns();
  }
  full_.design = design;
  project(full_, base.model_um + base.residual_um);
}

ModelExtender::~ModelExtender() = default;

int ModelExtender::search_stride(const Effect& effect, const std::vector<double>& candidates) const {
  const double period_s = ctx_.test.servo_period_s;
  if (!(period_s > 0) || candidates.empty()) return 1;
  // One row per millisecond (a 1 kHz servo: every row), if at least 2 000
  // rows are left to score on and every candidate's signature is resolved
  // at that spacing; else every row. (One step only, so one decimated copy.)
  const int stride = static_cast<int>(std::floor(1e-3 / period_s + 1e-6));
  if (stride < 2 || ctx_.test.samples() / static_cast<std::size_t>(stride) < 2000) return 1;
  for (double v : candidates)
    if (effect.coarsest_row_spacing_s(ctx_, v) < stride * period_s * (1 - 1e-6)) return 1;
  return stride;
}

const ModelExtender::Decimated* ModelExtender::decimated(int stride) const {
  std::lock_guard<std::mutex> lock(decimated_mutex_);
  std::unique_ptr<Decimated>& slot = decimated_;
  if (!slot) {
    slot = std::make_unique<Decimated>();
    slot->stride = stride;
    slot->test = every_nth_row(ctx_.test, stride);
    slot->ctx = std::make_unique<FitContext>(FitContext{ctx_.traj, slot->test});
    const Eigen::Index rows = static_cast<Eigen::Index>(slot->test.samples());
    Projection& p = slot->projection;
    auto design = std::make_shared<Eigen::MatrixXd>(rows, full_.design->cols());
    Eigen::VectorXd measured(rows);
    for (Eigen::Index c = 0; c < design->cols(); ++c)
      for (Eigen::Index r = 0; r < rows; ++r) (*design)(r, c) = (*full_.design)(r * stride, c);
    for (Eigen::Index r = 0; r < rows; ++r) measured(r) = full_.residual(r * stride);
    p.design = design;
    // The full model's residual on these rows, made orthogonal to the
    // model's columns on them (so the Frisch-Waugh-Lovell scores hold).
    project(p, measured);
  }
  return slot->projection.ready && slot->stride == stride ? slot.get() : nullptr;
}

double ModelExtender::Projection::reduction(const Eigen::MatrixXd& cols, Eigen::VectorXd* coef) const {
  // Frisch-Waugh-Lovell: the new columns' part orthogonal to the model.
  // Hot path of the search: the small matrices live on the stack.
  const Eigen::MatrixXd& model = *design;
  if (cols.cols() > kMaxEffectColumns || model.cols() > kMaxModelColumns) return 0;
  // cross = design^T cols (p x k), over blocks of rows small enough to stay
  // in the L1 cache, so the model's design is read from memory once for all k.
  CrossMatrix cross(model.cols(), cols.cols());
  tall_transpose_product(model, cols, cross);
  CrossMatrix solved(model.cols(), cols.cols());
  solved.noalias() = gram_inv * cross;
  SmallMatrix schur;
  small_gram(cols, schur);
  schur.noalias() -= cross.transpose() * solved;
  SmallVector rhs(cols.cols());
  tall_transpose_product(cols, residual, rhs);
  double scale = schur.diagonal().cwiseAbs().maxCoeff();
  if (!(scale > 0)) return 0;
  Eigen::LDLT<SmallMatrix> ldlt(schur);
  if (ldlt.info() != Eigen::Success || !(ldlt.vectorD().minCoeff() > 1e-10 * scale)) return 0;
  SmallVector beta = ldlt.solve(rhs);
  if (coef) *coef = beta;
  double r = rhs.dot(beta);
  return std::isfinite(r) && r > 0 ? r : 0;
}

bool ModelExtender::try_add(const ModelTerm& term, FittedEffect& out, double& residual_rms_um) const {
  const Effect* e = find_effect(term.name);
  if (!full_.ready || !e) return false;
  const Eigen::Index n = full_.residual.size();
  Term t{e, !term.fixed && !e->nonlinear_param().empty(), term.nonlinear, 0, e->columns()};
  if (t.searched) {
    // Candidates from every row (a spectrum sees the whole capture); the
    // search on every stride-th row where the signature allows it.
    const std::vector<double> cands = search_candidates(ctx_, t, full_.residual);
    const int stride = search_stride(*e, cands);
    const Decimated* thin = stride > 1 ? decimated(stride) : nullptr;
    const Projection& on = thin ? thin->projection : full_;
    Scorer scorer = [&on](const Eigen::MatrixXd& cols) { return on.reduction(cols, nullptr); };
    if (!cands.empty()) t.nonlinear = search_over(thin ? *thin->ctx : ctx_, t, cands, scorer);
  }
  Eigen::MatrixXd cols(n, t.ncols);
  Eigen::VectorXd beta;
  double red = 0;
  for (int it = 0; it < (e->shape_depends_on_size() ? 4 : 1); ++it) {
    e->design(ctx_, t.nonlinear, cols);
    red = full_.reduction(cols, &beta);
    if (beta.size() == 0) return false;
    if (e->shape_depends_on_size()) t.nonlinear = std::fabs(beta(0));
  }
  if (beta.size() != t.ncols) return false;
  out = FittedEffect{};
  out.name = e->name();
  out.nonlinear = t.nonlinear;
  out.params = e->report(beta, t.nonlinear);
  out.contribution_um = std::sqrt((cols * beta).squaredNorm() / static_cast<double>(n));
  residual_rms_um = std::sqrt(std::max(0.0, full_.rss - red) / static_cast<double>(n));
  return true;
}

}  // namespace circdiag
